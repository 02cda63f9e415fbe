"""Occupancy grids of a layout: conservative clearance, reachability, distance fields.

One grid concept serves three users: the world generator (is the goal
reachable from the start?), the held-out suites' solvability tests, and the
privileged planner (shortest paths to the goal). The grid covers the arena
plus one cell on every side (so the arena walls are cells too).

Clearance is a lower bound. A cell is *touched* when its centre lies within
``h = res / sqrt(2)`` of a shape (the cell's half diagonal: every cell a shape
enters is touched, even a post thinner than a cell). scipy's Euclidean
distance transform then gives, for every other cell centre ``c``, the
distance ``D`` to the nearest touched centre ``b``; the shape point ``q`` that
touched ``b`` is within ``h`` of it, so the true clearance at ``c`` is at least
``D - h``. Free space judged on this bound is never larger than the real free
space: a world passed as reachable is reachable, a world with gaps within
about ``h`` of the robot's width may be judged blocked (it is then excluded,
never produced).

The reachability check (:func:`free_path`) needs no distance transform: a
cell is free when the exact clearance of its centre exceeds the inflation
plus half a cell, computed only for the cells near each shape
(:func:`blocked`), so a check costs a small multiple of the number of cells
(``benchmarks/generate.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._scene import ROBOT_WIDTH

__all__ = ["ROBOT_INFLATE", "Grid", "blocked", "connected", "free_path", "occupancy"]

#: The default inflation of a free-path check: the robot's half width plus 3 cm,
#: the rule the held-out suites were checked with (sim/scenarios/README.md).
ROBOT_INFLATE = ROBOT_WIDTH / 2 + 0.03


@dataclass(frozen=True)
class Grid:
    """A conservative clearance grid over ``arena`` (see the module docstring).

    Attributes
    ----------
    origin : ndarray of shape (2,)
        World coordinates of cell ``(0, 0)``'s centre.
    res : float
        Cell side (m).
    clearance : ndarray of shape (ny, nx)
        Lower bound on the distance from each cell centre to the nearest shape
        (m); negative or zero on touched cells.
    """

    origin: np.ndarray
    res: float
    clearance: np.ndarray

    def cell(self, xy) -> tuple[int, int]:
        """``(row, col)`` of the cell containing point ``xy`` (clipped to the grid)."""
        ny, nx = self.clearance.shape
        col = round((float(xy[0]) - self.origin[0]) / self.res)
        row = round((float(xy[1]) - self.origin[1]) / self.res)
        return min(max(row, 0), ny - 1), min(max(col, 0), nx - 1)

    def lookup(self, xy: np.ndarray) -> np.ndarray:
        """Clearance of the cells containing the points ``xy`` (k, 2) (nearest cell)."""
        ny, nx = self.clearance.shape
        xy = np.asarray(xy, float).reshape(-1, 2)
        col = np.clip(np.rint((xy[:, 0] - self.origin[0]) / self.res).astype(int), 0, nx - 1)
        row = np.clip(np.rint((xy[:, 1] - self.origin[1]) / self.res).astype(int), 0, ny - 1)
        return self.clearance[row, col]


def blocked(boxes, circles, arena, *, res: float, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells whose centre lies within ``pad`` of a shape (exact distances, near each shape only).

    Returns ``(mask, origin)``: the ``(ny, nx)`` boolean grid over the arena
    plus one cell on every side, and the world position of cell ``(0, 0)``'s centre.
    """
    xmin, ymin, xmax, ymax = (float(v) for v in arena)
    nx = math.ceil((xmax - xmin) / res) + 2
    ny = math.ceil((ymax - ymin) / res) + 2
    origin = np.array([xmin - res / 2, ymin - res / 2])
    mask = np.zeros((ny, nx), bool)
    circles = np.asarray(circles, float).reshape(-1, 3)
    if len(circles):
        # Every circle over one common window of cells round its centre.
        k = math.ceil((circles[:, 2].max() + pad) / res) + 1
        off = np.arange(-k, k + 1)
        c0 = np.rint((circles[:, 0] - origin[0]) / res).astype(int)
        r0 = np.rint((circles[:, 1] - origin[1]) / res).astype(int)
        cols = c0[:, None, None] + off[None, None, :]
        rows = r0[:, None, None] + off[None, :, None]
        dx = origin[0] + cols * res - circles[:, 0, None, None]
        dy = origin[1] + rows * res - circles[:, 1, None, None]
        reach = (circles[:, 2] + pad)[:, None, None]
        hit = (dx * dx + dy * dy <= reach * reach) & (cols >= 0) & (cols < nx)
        hit &= (rows >= 0) & (rows < ny)
        rows, cols = np.broadcast_arrays(rows, cols)
        mask[rows[hit], cols[hit]] = True
    for x, y, hx, hy, yaw in np.asarray(boxes, float).reshape(-1, 5):
        c, s = math.cos(yaw), math.sin(yaw)
        ex, ey = abs(hx * c) + abs(hy * s) + pad, abs(hx * s) + abs(hy * c) + pad
        c_lo = max(math.floor((x - ex - origin[0]) / res), 0)
        c_hi = min(math.ceil((x + ex - origin[0]) / res), nx - 1)
        r_lo = max(math.floor((y - ey - origin[1]) / res), 0)
        r_hi = min(math.ceil((y + ey - origin[1]) / res), ny - 1)
        if c_lo > c_hi or r_lo > r_hi:
            continue
        px = origin[0] + np.arange(c_lo, c_hi + 1) * res - x
        py = origin[1] + np.arange(r_lo, r_hi + 1)[:, None] * res - y
        lx = np.abs(px * c + py * s) - hx
        ly = np.abs(py * c - px * s) - hy
        gap = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0)) + np.minimum(
            np.maximum(lx, ly), 0.0
        )
        mask[r_lo : r_hi + 1, c_lo : c_hi + 1] |= gap <= pad
    return mask, origin


def occupancy(boxes, circles, arena, *, res: float = 0.05) -> Grid:
    """The conservative clearance grid of the shapes over ``arena`` (xmin, ymin, xmax, ymax).

    Examples
    --------
    >>> import numpy as np
    >>> g = occupancy(np.zeros((0, 5)), np.array([[0.0, 0.0, 0.5]]), (-2, -2, 2, 2), res=0.1)
    >>> float(g.lookup([[1.5, 0.0]])[0]) <= 1.0  # 1 m from the pillar, a lower bound
    True
    """
    from scipy import ndimage

    h = res / math.sqrt(2)
    touched, origin = blocked(boxes, circles, arena, res=res, pad=h)
    if not touched.any():
        clearance = np.full(touched.shape, np.inf)
    else:
        clearance = ndimage.distance_transform_edt(~touched) * res - h
    return Grid(origin=origin, res=res, clearance=clearance)


def free_path(
    layout, arena, *, inflate: float = ROBOT_INFLATE, res: float = 0.05, goal_reach: float = 0.3
) -> bool:
    """Whether the start and the goal of ``layout`` lie in one free region.

    A cell is free when the exact clearance of its centre exceeds
    ``inflate + res / 2`` (then a disc of radius ``inflate`` fits all along
    the segment to a free neighbour); regions are 4-connected. The start counts
    from any free cell within one cell of it, the goal from any free cell
    within ``goal_reach`` of it (the env's goal tolerance, 0.3 m: the robot
    need not stand on the goal). ``True`` guarantees that a disc of radius
    ``inflate`` can move from next to the start to within ``goal_reach`` of
    the goal; ``False`` may be conservative by about ``res``.

    Examples
    --------
    >>> import numpy as np
    >>> from xain_verify.sim import load_scenario
    >>> s = load_scenario("stage1")
    >>> free_path(s.sample(np.random.default_rng(0)), s.arena)
    True
    """
    return connected(
        layout.boxes,
        layout.circles,
        arena,
        layout.start[:2],
        layout.goal,
        inflate=inflate,
        res=res,
        goal_reach=goal_reach,
    )


def connected(
    boxes,
    circles,
    arena,
    a,
    b,
    *,
    inflate: float = ROBOT_INFLATE,
    res: float = 0.05,
    goal_reach: float = 0.3,
) -> bool:
    """Whether points ``a`` (start) and ``b`` (goal) lie in one free region (see :func:`free_path`)."""
    from scipy import ndimage

    # Free: the exact clearance of the cell centre exceeds inflate + res / 2, so a
    # disc of radius inflate fits all along the segment to a free neighbour.
    mask, origin = blocked(boxes, circles, arena, res=res, pad=inflate + res / 2)
    regions, _ = ndimage.label(~mask)
    grid = Grid(origin=origin, res=res, clearance=np.zeros(mask.shape))
    starts = _labels_near(grid, regions, a, res * 1.01)
    goals = _labels_near(grid, regions, b, goal_reach)
    return bool(starts & goals)


def _labels_near(grid: Grid, regions: np.ndarray, xy, radius: float) -> set:
    """Region labels (free regions only) of the cells within ``radius`` of ``xy``."""
    ny, nx = regions.shape
    row, col = grid.cell(xy)
    k = math.ceil(radius / grid.res)
    r0, r1, c0, c1 = max(row - k, 0), min(row + k, ny - 1), max(col - k, 0), min(col + k, nx - 1)
    rows, cols = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
    px, py = grid.origin[0] + cols * grid.res, grid.origin[1] + rows * grid.res
    near = np.hypot(px - float(xy[0]), py - float(xy[1])) <= radius
    labels = regions[rows[near], cols[near]]
    return set(labels[labels != 0].tolist())
