"""Pictures: the env's top-down ``rgb_array`` frame and the trajectory plot.

The frame is drawn with numpy alone (no GUI, no matplotlib), the plot with
matplotlib's Agg backend and written atomically.
"""

from __future__ import annotations

import io
import os

import numpy as np

from .._io import atomic_write_bytes
from ._lidar import BEAM_ANGLES
from ._scene import ROBOT_LENGTH, ROBOT_WIDTH, footprint_clearance, point_clearance

__all__ = ["collision_target", "plot_comparison", "plot_trajectories", "top_down"]

FRAME_PIXELS = 320  # long side of an rgb_array frame
_MARGIN = 0.3  # m drawn around the arena, so that its walls show
_OBSTACLE = np.array([70, 70, 80], np.uint8)
_PEDESTRIAN = np.array([230, 140, 40], np.uint8)
_ROBOT = np.array([40, 90, 200], np.uint8)
_GOAL = np.array([40, 170, 70], np.uint8)
_HIT = np.array([220, 30, 30], np.uint8)

#: The last frame's free-space mask, kept with the layout object it belongs to
#: (compared by identity: ids of freed layouts get reused).
_static_cache: list = [None, None, None]  # layout, arena, mask


def _pixel_grid(arena):
    xmin, ymin, xmax, ymax = arena
    scale = FRAME_PIXELS / max(xmax - xmin, ymax - ymin)
    w, h = round((xmax - xmin) * scale), round((ymax - ymin) * scale)
    xs = xmin + (np.arange(w) + 0.5) / scale
    ys = ymax - (np.arange(h) + 0.5) / scale  # row 0 at the top
    return scale, np.stack(np.meshgrid(xs, ys), axis=-1)


def top_down(*, layout, arena, pose, pedestrians, radii, scan, max_range) -> np.ndarray:
    """A ``(H, W, 3)`` uint8 top-down frame of the arena.

    Obstacles dark grey, pedestrians orange, the robot's footprint blue, the
    goal green, and the lidar's hit points red.
    """
    m = _MARGIN
    arena = (arena[0] - m, arena[1] - m, arena[2] + m, arena[3] + m)
    scale, xy = _pixel_grid(arena)
    if _static_cache[0] is not layout or _static_cache[1] != arena:
        free = point_clearance(xy.reshape(-1, 2), layout.boxes, layout.circles) >= 0
        _static_cache[:] = [layout, arena, free.reshape(xy.shape[:2])]
    img = np.full((*xy.shape[:2], 3), 255, np.uint8)
    img[~_static_cache[2]] = _OBSTACLE
    gx, gy = layout.goal
    img[np.hypot(xy[..., 0] - gx, xy[..., 1] - gy) < 0.3] = _GOAL
    for (px, py, _), r in zip(pedestrians, radii, strict=True):
        img[np.hypot(xy[..., 0] - px, xy[..., 1] - py) < r] = _PEDESTRIAN
    x, y, th = pose
    rx, ry = xy[..., 0] - x, xy[..., 1] - y
    along = np.abs(rx * np.cos(th) + ry * np.sin(th)) <= ROBOT_LENGTH / 2
    across = np.abs(-rx * np.sin(th) + ry * np.cos(th)) <= ROBOT_WIDTH / 2
    img[along & across] = _ROBOT
    hit = scan < max_range
    hx = x + scan[hit] * np.cos(th + BEAM_ANGLES[hit])
    hy = y + scan[hit] * np.sin(th + BEAM_ANGLES[hit])
    col = ((hx - arena[0]) * scale).astype(int)
    row = ((arena[3] - hy) * scale).astype(int)
    ok = (row >= 0) & (row < img.shape[0]) & (col >= 0) & (col < img.shape[1])
    img[row[ok], col[ok]] = _HIT
    return img


#: At most this many episodes get a panel of their own when their layouts differ.
MAX_PANELS = 9


def plot_trajectories(
    path: str | os.PathLike[str],
    *,
    scenario,
    layouts,
    trajectories,
    schema,
    title="",
    marks=(),
    footprints: bool = False,
    highlight=(),
) -> None:
    """Save a PNG of episodes in one scenario.

    When every episode has the same obstacles (a fixed world such as
    ``heldout_plus``) all paths share one panel; otherwise each of the first
    ``MAX_PANELS`` episodes gets a panel with its own obstacles.

    Parameters
    ----------
    path : path-like
        The PNG to write (atomically).
    scenario : Scenario
    layouts : list of Layout
        The layout of each episode.
    trajectories : list of Trajectory
        Robot paths (coloured by outcome), pedestrian paths (thin orange),
        the steps inside oscillation windows (thick magenta), dithering
        steps (purple crosses), the stuck place (a dashed red circle of the
        stuck radius where the final stuck window starts) and, at a
        collision, the final footprint and the shape it hit (red outlines).
    schema : Schema
        For the actions' turn directions.
    marks : sequence of (name, function)
        A task's own step flags, ``function(trajectory) -> bool (T,)``: the
        robot's position after each flagged step is drawn as a red dot (the
        warehouse's blocking spots, see ``NavEnv.plot_marks``).
    footprints : bool
        Draw the robot's footprint and heading at every pose (replays: a
        short run where the path alone may be a dot).
    highlight : sequence of int
        With ``footprints``: steps whose footprint is drawn in red (the
        steps with the forbidden action).

    The title says how many of the episodes are drawn; the legend has an
    entry for every marker.
    """
    same = all(
        np.array_equal(lay.boxes, layouts[0].boxes)
        and np.array_equal(lay.circles, layouts[0].circles)
        for lay in layouts
    )
    if same:
        panels = [[(layouts[0], list(trajectories), "")]]
    else:
        cells = [
            (lay, [t], f"seed {t.seed}: {t.event}")
            for lay, t in list(zip(layouts, trajectories, strict=True))[:MAX_PANELS]
        ]
        cols = min(len(cells), 3)
        panels = [cells[i : i + cols] for i in range(0, len(cells), cols)]
    shown = len(trajectories) if same else min(len(trajectories), MAX_PANELS)
    title = f"{title or scenario.name}\n{_shown(shown, len(trajectories))}"
    size = 6.4 if same else 3.2
    style = {"footprints": footprints, "highlight": set(highlight)}
    _save_grid(path, scenario, panels, schema, title, size=size, marks=marks, style=style)


def _shown(n: int, m: int) -> str:
    if n == m:
        return f"all {m} episode{'s' if m != 1 else ''} shown"
    return f"{n} of {m} episodes shown (the first {n} seeds)"


def plot_comparison(
    path: str | os.PathLike[str],
    *,
    scenario,
    runs: dict,
    schema,
    rows: int = 3,
    title="",
    marks=(),
) -> None:
    """Save a PNG in the style of the paper's Figure 4: the same episodes under several policies.

    Parameters
    ----------
    path : path-like
        The PNG to write (atomically).
    scenario : Scenario
    runs : dict
        Policy label -> list of Trajectory, all on the same seeds (so the
        same layouts); one column per policy, "before" first.
    schema : Schema
    rows : int
        The first ``rows`` episodes get a row each.
    marks : sequence of (name, function)
        As for :func:`plot_trajectories`.
    """
    labels = list(runs)
    n = min(rows, min(len(t) for t in runs.values()))
    panels = [
        [
            (
                runs[label][i].layout,
                [runs[label][i]],
                f"{label}, seed {runs[label][i].seed}: {runs[label][i].event}",
            )
            for label in labels
        ]
        for i in range(n)
    ]
    total = min(len(t) for t in runs.values())
    title = f"{title or scenario.name}\n{_shown(n, total)} per policy"
    _save_grid(path, scenario, panels, schema, title, size=3.6, marks=marks)


def _save_grid(path, scenario, panels, schema, title, *, size, marks=(), style=None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    rows, cols = len(panels), max(len(r) for r in panels)
    fig = Figure(
        figsize=(size * cols, size * rows * _aspect(scenario.arena)), dpi=120, layout="constrained"
    )
    axes = fig.subplots(rows, cols, squeeze=False)
    labelled = set()

    def label(name):
        if name in labelled:
            return None
        labelled.add(name)
        return name

    for r in range(rows):
        for c in range(cols):
            ax = axes[r, c]
            if c >= len(panels[r]):
                ax.set_axis_off()
                continue
            layout, trajs, panel_title = panels[r][c]
            _draw_panel(ax, scenario, layout, trajs, schema, label, marks, **(style or {}))
            if panel_title:
                ax.set_title(panel_title, fontsize=8)
    fig.suptitle(title)
    fig.legend(loc="outside lower center", ncols=5, fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def _draw_panel(
    ax, scenario, layout, trajectories, schema, label, marks=(), footprints=False, highlight=()
) -> None:
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Rectangle

    from .metrics import (
        STUCK_RADIUS_M,
        dither_steps,
        steps_in_flagged_windows,
        stuck_start,
        turn_signs,
    )

    for bx, by, hx, hy, yaw in layout.boxes:
        corner = np.array([bx, by]) - _rot(yaw) @ np.array([hx, hy])
        ax.add_patch(
            Rectangle(
                corner,
                2 * hx,
                2 * hy,
                angle=np.degrees(yaw),
                color="0.35",
                zorder=1,
                label=label("obstacle"),
            )
        )
    for cx, cy, r in layout.circles:
        ax.add_patch(Circle((cx, cy), r, color="0.35", zorder=1, label=label("obstacle")))
    colours = {"goal": "tab:blue", "collision": "tab:red", "timeout": "tab:gray"}
    for traj in trajectories:
        if traj.pedestrians is not None and traj.pedestrians.size:
            for i in range(traj.pedestrians.shape[1]):
                ped = traj.pedestrians[:, i, :2]
                ax.plot(
                    *ped.T,
                    color="tab:orange",
                    lw=0.6,
                    alpha=0.6,
                    zorder=2,
                    label=label("pedestrian"),
                )
        p = traj.poses[:, :2]
        event = traj.event or "unfinished"
        ax.plot(
            *p.T, color=colours.get(event, "k"), lw=1.2, zorder=3, label=label(f"path: {event}")
        )
        if footprints:
            _draw_footprints(ax, traj.poses, highlight, label)
        signs = turn_signs(traj.actions, schema)
        mask = steps_in_flagged_windows(signs)
        if mask.any():
            steps = np.flatnonzero(mask)
            segments = np.stack([p[steps], p[steps + 1]], axis=1)
            ax.add_collection(
                LineCollection(
                    segments,
                    colors="magenta",
                    linewidths=3.0,
                    alpha=0.7,
                    zorder=4,
                    label=label("oscillation"),
                )
            )
        dither = np.flatnonzero(dither_steps(signs))
        if dither.size:
            ax.plot(
                *p[dither].T, "x", color="purple", ms=5, mew=1.0, zorder=6, label=label("dither")
            )
        stuck = stuck_start(traj)
        if stuck is not None:
            ax.add_patch(
                Circle(
                    p[stuck],
                    STUCK_RADIUS_M,
                    fill=False,
                    ec="red",
                    ls="--",
                    lw=1.5,
                    zorder=7,
                    label=label("stuck"),
                )
            )
        for name, flags in marks:
            steps = np.flatnonzero(flags(traj))
            if steps.size:
                ax.plot(*p[steps + 1].T, "o", color="red", ms=4, zorder=6, label=label(name))
        if traj.event == "collision":
            _draw_collision(ax, traj, layout, label)
        ax.plot(*p[0], "o", color="k", ms=4, zorder=5, label=label("start"))
        ax.plot(*traj.goal, "*", color="tab:green", ms=12, zorder=5, label=label("goal"))
    xmin, ymin, xmax, ymax = scenario.arena
    ax.set_xlim(xmin - 0.3, xmax + 0.3)
    ax.set_ylim(ymin - 0.3, ymax + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _draw_footprints(ax, poses, highlight, label) -> None:
    """The robot's footprint and a heading arrow at every pose; ``highlight`` steps in red."""
    from matplotlib.patches import Rectangle

    for i, (x, y, th) in enumerate(poses):
        bad = i in highlight
        colour = "red" if bad else "tab:blue"
        corner = np.array([x, y]) - _rot(th) @ np.array([ROBOT_LENGTH / 2, ROBOT_WIDTH / 2])
        name = "step with the forbidden action" if bad else "footprint and heading, every step"
        ax.add_patch(
            Rectangle(
                corner,
                ROBOT_LENGTH,
                ROBOT_WIDTH,
                angle=np.degrees(th),
                fill=bad,
                alpha=0.35 if bad else 0.6,
                fc=colour,
                ec=colour,
                lw=0.8,
                zorder=4,
                label=label(name),
            )
        )
        d = 0.6 * ROBOT_LENGTH
        ax.annotate(
            "",
            (x + d * np.cos(th), y + d * np.sin(th)),
            (x, y),
            arrowprops={"arrowstyle": "->", "color": colour, "lw": 0.8},
            zorder=4,
        )


def _draw_collision(ax, traj, layout, label) -> None:
    """The final footprint and the shape nearest to it (what was hit), outlined in red."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    pose = traj.poses[-1]
    x, y, th = pose
    corner = np.array([x, y]) - _rot(th) @ np.array([ROBOT_LENGTH / 2, ROBOT_WIDTH / 2])
    ax.add_patch(
        Rectangle(
            corner,
            ROBOT_LENGTH,
            ROBOT_WIDTH,
            angle=np.degrees(th),
            fill=False,
            ec="red",
            lw=1.5,
            zorder=8,
            label=label("final pose (collision)"),
        )
    )
    hit = collision_target(traj, layout)
    if hit is None:
        return
    kind, shape = hit
    style = {"fill": False, "ec": "red", "lw": 2.0, "hatch": "///", "zorder": 8}
    if kind == "box":
        bx, by, hx, hy, yaw = shape
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ _rot(yaw).T + [bx, by]
        ax.add_patch(Polygon(corners, label=label("hit"), **style))
    else:
        cx, cy, r = shape
        ax.add_patch(Circle((cx, cy), r, label=label("hit"), **style))


def collision_target(traj, layout):
    """What the robot's final footprint hit: ``(kind, shape)`` or None.

    ``kind`` is ``"box"`` (shape ``x, y, half_x, half_y, yaw``), ``"cylinder"``
    or ``"pedestrian"`` (shape ``x, y, radius``): the shape with the smallest
    gap to the footprint at the last pose (the one it overlaps).
    """
    pose = traj.poses[-1]
    peds = np.zeros((0, 3))
    if traj.pedestrians is not None and traj.pedestrians.size and len(layout.radii):
        peds = np.column_stack([traj.pedestrians[-1, :, :2], layout.radii])
    circles = layout.circles.reshape(-1, 3)
    gaps = footprint_clearance(pose, layout.boxes, np.vstack([circles, peds]))
    if not gaps.size:
        return None
    k = int(np.argmin(gaps))
    nb, nc = len(layout.boxes), len(circles)
    if k < nb:
        return "box", layout.boxes[k]
    if k < nb + nc:
        return "cylinder", circles[k - nb]
    return "pedestrian", peds[k - nb - nc]


def _rot(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def _aspect(arena) -> float:
    xmin, ymin, xmax, ymax = arena
    return min(max((ymax - ymin) / (xmax - xmin), 0.5), 2.0)
