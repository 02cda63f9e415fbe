"""Episodes as JSON: the *scene record* of a trajectory, and the eval file's format.

A scene record is what ``xain-verify eval --json`` (per episode) and
``xain-verify replay --save`` write of a run and its world, and what
:mod:`xain_verify.report` reads back and draws. It lives here, below both
its writers (:mod:`xain_verify.tables`, the CLI) and its reader.

Scene record (a JSON object)
    ``view``: ``[xmin, ymin, xmax, ymax]`` in m, the part of the world to
    draw; ``goal``: ``[x, y]``; ``boxes``: ``[[x, y, half_x, half_y, yaw],
    ...]``; ``circles``: ``[[x, y, r], ...]``; ``poses``: the robot's ``[x, y,
    heading]`` from the reset to the last step (T + 1 rows); ``actions``: the
    T action indices; ``event``: how the episode ended (or null);
    ``pedestrians``: ``[[x, y], ...]`` of each pedestrian at every
    ``pedestrian_every``-th pose (rows for poses 0, k, 2k, ...; or empty) and
    ``radii`` their radii; ``footprint``: the robot's
    ``[length, width]`` (or null). Lengths in cm precision.
"""

from __future__ import annotations

import numpy as np

__all__ = ["EVAL_FORMAT", "EVAL_VERSION", "scene_record"]

#: The ``format`` and ``format_version`` of an ``xain-verify eval --json`` file.
EVAL_FORMAT, EVAL_VERSION = "xain-eval", 1


def _r(a, nd=2) -> list:
    return np.round(np.asarray(a, dtype=np.float64), nd).tolist()


def scene_record(traj, *, layout=None, view=None, footprint=None, pedestrian_every=5) -> dict:
    """A trajectory and its world as a scene record (the encoding: see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        With ``poses`` and ``goal``; ``pedestrians`` when the world has any.
    layout : Layout, optional
        Default: ``traj.layout``. Its boxes and circles are drawn.
    view : sequence of 4 floats, optional
        The part of the world to draw; default the bounding box of the
        path, the goal, the circles and the pedestrians, with 0.6 m around.
    footprint : (length, width), optional
        The robot's footprint (m), drawn at every pose of a replay.
    pedestrian_every : int
        Pedestrian positions are kept at every k-th pose (default 5, every
        0.5 s: tracks, not collisions, are drawn from them).
    """
    layout = traj.layout if layout is None else layout
    poses = np.asarray(traj.poses, dtype=np.float64).reshape(-1, 3)
    boxes = np.zeros((0, 5)) if layout is None else np.asarray(layout.boxes).reshape(-1, 5)
    circles = np.zeros((0, 3)) if layout is None else np.asarray(layout.circles).reshape(-1, 3)
    peds = traj.pedestrians
    peds = np.zeros((0, 0, 2)) if peds is None or not np.size(peds) else np.asarray(peds)[..., :2]
    radii = [] if layout is None or not peds.size else _r(layout.radii)
    goal = np.asarray(traj.goal, dtype=np.float64).reshape(2)
    if view is None:
        pts = np.vstack([poses[:, :2], goal[None], circles[:, :2], peds.reshape(-1, 2)])
        lo, hi = pts.min(0) - 0.6, pts.max(0) + 0.6
        view = (*lo, *hi)
    return {
        "view": _r(view),
        "goal": _r(goal),
        "boxes": _r(boxes, 3),
        "circles": _r(circles, 3),
        "poses": _r(poses),
        "actions": np.asarray(traj.actions, dtype=np.int64).tolist(),
        "event": traj.event,
        "pedestrians": _r(peds[::pedestrian_every]),
        "pedestrian_every": int(pedestrian_every),
        "radii": radii,
        "footprint": None if footprint is None else _r(footprint, 3),
    }
