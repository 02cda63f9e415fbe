"""SVG drawings of the report: the robot's polar occupancy grid and top-down scenes.

Every drawing is inline SVG text. Strings never come from files here except
through :func:`esc`; numbers are formatted by this module.

Polar grid: the robot sits at the centre facing up; ring ``r`` (row ``r``,
nearest first) is drawn with the same thickness for every ring, so the near
cells that matter most are as large as the far ones (the ring edges in
metres are written along the right edge); sector ``c`` spans the schema's
``col_edges_deg`` (0 straight ahead, + to the left). The cell shapes are
defined once per page (``<defs>``) and each frame only references (``<use>``) the
occupied ones: a report of 1,000 witnesses stays a few MB.
"""

from __future__ import annotations

import math
from html import escape
from urllib.parse import quote

import numpy as np

__all__ = ["esc"]


def esc(text) -> str:
    """Text from a file for HTML text or a quoted attribute (``&<>"'`` escaped)."""
    return escape(str(text), quote=True)


# ----------------------------------------------------------------------------- polar grid

_W, _H = 240, 232  # frame viewBox
_CX, _CY = 120, 122
_R0, _DR = 12.0, 13.0  # robot disc radius, ring thickness (px)


def _ring(r: float) -> float:
    return _R0 + r * _DR


def _xy(radius: float, bearing_deg: float) -> tuple[float, float]:
    b = math.radians(bearing_deg)
    return _CX - radius * math.sin(b), _CY - radius * math.cos(b)


def _sector(r_in: float, r_out: float, a0: float, a1: float) -> str:
    """Path of an annular sector from bearing a0 (right) to a1 (left), in degrees."""
    x0, y0 = _xy(r_out, a0)
    x1, y1 = _xy(r_out, a1)
    x2, y2 = _xy(r_in, a1)
    x3, y3 = _xy(r_in, a0)
    large = 1 if a1 - a0 > 180 else 0
    return (
        f"M{x0:.1f} {y0:.1f}A{r_out:.1f} {r_out:.1f} 0 {large} 0 {x1:.1f} {y1:.1f}"
        f"L{x2:.1f} {y2:.1f}A{r_in:.1f} {r_in:.1f} 0 {large} 1 {x3:.1f} {y3:.1f}Z"
    )


class GridGeometry:
    """One schema grid's shapes: ``defs()`` once per page, then ``frame(...)`` per frame."""

    def __init__(self, key: int, grid) -> None:
        self.key = key
        self.rows, self.cols = grid.rows, grid.cols
        self.row_edges = [float(e) for e in grid.row_edges_m]
        self.col_edges = [float(e) for e in grid.col_edges_deg]
        self.names = grid.frames

    def cell_id(self, r: int, c: int) -> str:
        return f"g{self.key}r{r}c{c}"

    def defs(self) -> str:
        """The cell shapes, defined once per page; each frame uses (``<use>``) the cells it marks."""
        out = [f'<polygon id="g{self.key}star" points="{_star(0, 0, -7)}"/>']
        for r in range(self.rows):
            for c in range(self.cols):
                d = _sector(_ring(r), _ring(r + 1), self.col_edges[c], self.col_edges[c + 1])
                out.append(f'<path id="{self.cell_id(r, c)}" d="{d}"/>')
        return "".join(out)

    def background_css(self) -> str:
        """CSS giving every frame of this grid its empty grid, robot and labels as one
        background image: drawn once and reused, where a ``<use>`` of 70 cells per frame
        would make the browser clone them for every frame (slow for 1,000 witnesses)."""
        out = [f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {_W} {_H}">']
        out.append('<g fill="#fff" stroke="#b9bcc8" stroke-width=".6">')
        for r in range(self.rows):
            for c in range(self.cols):
                d = _sector(_ring(r), _ring(r + 1), self.col_edges[c], self.col_edges[c + 1])
                out.append(f'<path d="{d}"/>')
        out.append('</g><g font-size="9" fill="#555" font-family="sans-serif">')
        out.append(f'<circle cx="{_CX}" cy="{_CY}" r="{_R0 - 3}" fill="#2f6fd0"/>')
        out.append(f'<path d="M{_CX} {_CY - _R0 + 2}l-4 8h8z" fill="#fff"/>')
        # Ring edges (m) in the empty wedge behind the robot; sector edges (deg) at the rim.
        for r, e in enumerate(self.row_edges):
            x, y = _xy(_ring(r), -160)
            out.append(
                f'<text x="{x + 2:.0f}" y="{y + 3:.0f}">{e:g}{" m" if r == self.rows else ""}</text>'
            )
        for a in (self.col_edges[0], 0.0, self.col_edges[-1]):
            x, y = _xy(_ring(self.rows) + 8, a)
            out.append(f'<text x="{x:.0f}" y="{y + 3:.0f}" text-anchor="middle">{a:+g}°</text>')
        out.append("</g></svg>")
        uri = "data:image/svg+xml," + quote("".join(out), safe=" =:/,.-")
        return f'svg.grid.g{self.key}{{background:url("{uri}") 0 0/100% 100% no-repeat}}'

    def goal_marker(self, dist: float, bearing_rad: float) -> str:
        """A star at the goal's bearing; inside the grid at its distance, else at the rim."""
        edges = self.row_edges
        if dist >= edges[-1]:
            radius = _ring(self.rows) + 4
        elif dist <= edges[0]:
            radius = _R0
        else:
            r = int(np.searchsorted(edges, dist, side="right")) - 1
            frac = (dist - edges[r]) / (edges[r + 1] - edges[r])
            radius = _ring(r + frac)
        x, y = _xy(radius, math.degrees(bearing_rad))
        return (
            f'<line x1="{_CX}" y1="{_CY}" x2="{x:.1f}" y2="{y:.1f}" class="goal-ray"/>'
            f'<use href="#g{self.key}star" x="{x:.1f}" y="{y:.1f}" class="goal"/>'
        )

    def frame(
        self,
        k: int,
        occupied: np.ndarray,
        moving: np.ndarray,
        need: dict,
        goal: str,
        label: str,
    ) -> str:
        """One frame: occupied cells filled, moving cells ringed, cells the leaf tests outlined."""
        out = [f'<svg class="grid g{self.key}" viewBox="0 0 {_W} {_H}"><title>{esc(label)}</title>']
        for r, c in zip(*np.nonzero(occupied), strict=True):
            out.append(f'<use href="#{self.cell_id(r, c)}" class="occ"/>')
        for (r, c), want in need.items():
            out.append(
                f'<use href="#{self.cell_id(r, c)}" class="{"need1" if want else "need0"}"/>'
            )
        for r, c in zip(*np.nonzero(moving), strict=True):
            out.append(f'<use href="#{self.cell_id(r, c)}" class="mov"/>')
        out.append(goal)
        out.append(f'<text x="4" y="14" class="fname">{esc(self.names[k])}</text></svg>')
        return "".join(out)


# ----------------------------------------------------------------------------- scenes

_EVENT_CLASS = {"goal": "ev-goal", "collision": "ev-collision", "timeout": "ev-timeout"}


def _star(x: float, y: float, r: float) -> str:
    pts = []
    for k in range(10):
        rr = r if k % 2 == 0 else r * 0.42
        a = math.pi / 2 + k * math.pi / 5
        pts.append(f"{x + rr * math.cos(a):.3f},{y + rr * math.sin(a):.3f}")
    return " ".join(pts)


def _footprint(pose, length: float, width: float) -> str:
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    corners = [(length / 2, width / 2), (-length / 2, width / 2)]
    corners += [(-length / 2, -width / 2), (length / 2, -width / 2)]
    return " ".join(f"{x + c * a - s * b:.3f},{y + s * a + c * b:.3f}" for a, b in corners)


def scene_svg(
    scene,
    *,
    width: int,
    footprint: tuple | None = None,
    highlight=(),
    every: int = 1,
    label: str = "",
) -> str:
    """A top-down scene: shapes, pedestrian tracks, the robot's path and the goal.

    World coordinates (m) in a y-up group. With ``footprint`` (length,
    width) the robot's footprint and a heading tick are drawn at every
    ``every``-th pose; poses in ``highlight`` (step indices) in red.
    """
    x0, y0, x1, y1 = scene.view
    w, h = x1 - x0, y1 - y0
    height = max(40, round(width * h / w))
    unit = w / width  # metres per pixel
    out = [
        f'<svg class="scene" viewBox="{x0:.3f} {-y1:.3f} {w:.3f} {h:.3f}" width="{width}" '
        f'height="{height}" role="img" aria-label="{esc(label)}"><title>{esc(label)}</title>'
        f'<rect x="{x0:.3f}" y="{-y1:.3f}" width="{w:.3f}" height="{h:.3f}" class="bg"/>'
        '<g transform="scale(1,-1)">'
    ]
    for bx, by, hx, hy, yaw in scene.boxes:
        out.append(
            f'<rect x="{-hx:.3f}" y="{-hy:.3f}" width="{2 * hx:.3f}" height="{2 * hy:.3f}" '
            f'transform="translate({bx:.3f} {by:.3f}) rotate({math.degrees(yaw):.2f})" '
            'class="obst"/>'
        )
    for cx, cy, r in scene.circles:
        out.append(f'<circle cx="{cx:.3f}" cy="{cy:.3f}" r="{r:.3f}" class="obst"/>')
    if scene.pedestrians.size:
        for i in range(scene.pedestrians.shape[1]):
            pts = " ".join(f"{x:.2f},{y:.2f}" for x, y in scene.pedestrians[:, i])
            out.append(
                f'<polyline points="{pts}" class="ped-track" stroke-width="{1.2 * unit:.4f}"/>'
            )
            px, py = scene.pedestrians[-1, i]
            r = float(scene.radii[i]) if i < len(scene.radii) else 0.2
            out.append(f'<circle cx="{px:.2f}" cy="{py:.2f}" r="{r:.3f}" class="ped"/>')
    poses = scene.poses
    if footprint is not None:
        length, fw = footprint
        marked = set(int(s) for s in highlight)
        for i in range(0, len(poses), max(1, every)):
            cls = "fp fp-bad" if i in marked else "fp"
            x, y, th = poses[i]
            tip = (x + math.cos(th) * length * 0.75, y + math.sin(th) * length * 0.75)
            out.append(
                f'<polygon points="{_footprint(poses[i], length, fw)}" class="{cls}" '
                f'stroke-width="{unit:.4f}"/>'
                f'<line x1="{x:.3f}" y1="{y:.3f}" x2="{tip[0]:.3f}" y2="{tip[1]:.3f}" '
                f'class="{"hd hd-bad" if i in marked else "hd"}" stroke-width="{1.4 * unit:.4f}"/>'
            )
    pts = " ".join(f"{x:.2f},{y:.2f}" for x, y in poses[:, :2])
    ev = _EVENT_CLASS.get(scene.event or "", "ev-other")
    out.append(f'<polyline points="{pts}" class="path {ev}" stroke-width="{2 * unit:.4f}"/>')
    sx, sy = poses[0, :2]
    out.append(f'<circle cx="{sx:.3f}" cy="{sy:.3f}" r="{3 * unit:.3f}" class="start"/>')
    gx, gy = scene.goal
    out.append(f'<polygon points="{_star(gx, gy, 7 * unit)}" class="goal"/>')
    if scene.event == "collision":
        out.append(
            f'<circle cx="{poses[-1, 0]:.3f}" cy="{poses[-1, 1]:.3f}" r="{6 * unit:.3f}" '
            f'class="hit" stroke-width="{1.5 * unit:.4f}"/>'
        )
    out.append("</g></svg>")
    return "".join(out)
