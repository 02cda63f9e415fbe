"""Warehouse metrics: blocking, following distance, success per stage.

Pure functions of recorded :class:`~xain_verify.sim.metrics.Trajectory` records
(robot poses, the person's poses, the final event), so that each can be checked
on a hand-made trajectory. The person is the only pedestrian of a warehouse
episode (``traj.pedestrians[:, 0]``); its third column is the direction the
person *wants* to walk (towards its next waypoint), also while it waits.

Blocking rule
-------------
The person walks its route and needs a free strip ahead of it: the rectangle
``PERSON_RADIUS + BLOCK_LOOKAHEAD`` m long in its walking direction, starting at
its centre, and ``2 * PERSON_RADIUS`` wide. The robot *stands in the person's
path* when its bounding circle (radius ``ROBOT_RADIUS``, the footprint's
half-diagonal) meets that strip: in the person's frame (x along the walking
direction) the robot's centre has ``0 <= x <= PERSON_RADIUS + BLOCK_LOOKAHEAD +
ROBOT_RADIUS`` and ``|y| <= PERSON_RADIUS + ROBOT_RADIUS``. A robot beside or
behind the person never blocks it; a robot in front does, however it faces.

The env applies the same rule (:func:`in_path`) at every step: after the robot
has moved, the person waits for that step if the robot stands in its path, and
walks otherwise. So step ``t`` (from pose ``t`` to ``t + 1``) is a *blocking
step* when ``in_path(robot pose t + 1, person pose t)``, and

- **% of time blocking** = 100 x blocking steps / steps of the episode, averaged
  over episodes (the paper's Table III "Avg % blocking").

Following
---------
- **following distance**: centre-to-centre distance between robot and person
  after each step, averaged over the episode;
- **% in band**: share of those steps with the distance inside the following
  band ``[FOLLOW_MIN, FOLLOW_MAX]`` (the env's reward band, 0.8 .. 2.0 m).

Success per stage: stage 1 (leave the room) and stage 2 (leave and find the
person) succeed with event ``"goal"``; stage 3 (follow) also ends with
``"goal"`` when the episode ran its full length without a collision or losing
the person and at least ``FOLLOW_SUCCESS_SHARE`` of the steps were in the band.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ._pedestrians import ROBOT_RADIUS
from .metrics import Trajectory, step_lengths, wilson_interval

__all__ = [
    "BLOCK_LOOKAHEAD",
    "COLUMNS",
    "FOLLOW_MAX",
    "FOLLOW_MIN",
    "FOLLOW_SUCCESS_SHARE",
    "IN_FRONT_M",
    "PERSON_RADIUS",
    "blocking_steps",
    "following_distances",
    "in_path",
    "warehouse_episode_metrics",
    "warehouse_summary",
]

#: The person's radius (m).
PERSON_RADIUS = 0.25
#: Free walking space (m) the person needs ahead of its body.
BLOCK_LOOKAHEAD = 0.5
#: How far in front of the person a robot blocks it (m, from the person's centre to the
#: robot's): the blocking strip's length, and the distance the metric's title names.
IN_FRONT_M = PERSON_RADIUS + BLOCK_LOOKAHEAD + ROBOT_RADIUS
#: The following band (m, centre to centre).
FOLLOW_MIN, FOLLOW_MAX = 0.8, 2.0
#: Share of stage-3 steps in the band that makes a follow episode a success.
FOLLOW_SUCCESS_SHARE = 0.5


def in_path(
    robot_xy,
    person_xy,
    person_heading,
    *,
    person_radius: float = PERSON_RADIUS,
    lookahead: float = BLOCK_LOOKAHEAD,
) -> np.ndarray:
    """Whether the robot stands in the person's path (the rule above), elementwise.

    Parameters
    ----------
    robot_xy, person_xy : array-like of shape (..., 2)
        Centres (m).
    person_heading : array-like of shape (...)
        The person's walking direction (rad).
    """
    r = np.asarray(robot_xy, float)
    p = np.asarray(person_xy, float)
    h = np.asarray(person_heading, float)
    dx, dy = r[..., 0] - p[..., 0], r[..., 1] - p[..., 1]
    c, s = np.cos(h), np.sin(h)
    along, across = dx * c + dy * s, dy * c - dx * s
    return (
        (along >= 0.0)
        & (along <= person_radius + lookahead + ROBOT_RADIUS)
        & (np.abs(across) <= person_radius + ROBOT_RADIUS)
    )


def _person(traj: Trajectory) -> np.ndarray:
    peds = traj.pedestrians
    if peds is None or peds.ndim != 3 or peds.shape[1] < 1:
        raise ValueError("a warehouse trajectory records the person as pedestrian 0")
    return peds[:, 0]


def blocking_steps(traj: Trajectory) -> np.ndarray:
    """Boolean ``(T,)``: step ``t`` is one where the robot made the person wait."""
    person = _person(traj)
    return in_path(traj.poses[1:, :2], person[:-1, :2], person[:-1, 2])


def following_distances(traj: Trajectory) -> np.ndarray:
    """Robot-to-person centre distance after each step, ``(T,)``."""
    person = _person(traj)
    d = traj.poses[1:, :2] - person[1:, :2]
    return np.hypot(d[:, 0], d[:, 1])


def warehouse_episode_metrics(
    traj: Trajectory, *, band: tuple[float, float] = (FOLLOW_MIN, FOLLOW_MAX)
) -> dict:
    """Per-episode warehouse quantities.

    Keys: ``stage``, ``event``, ``success``, ``crash``, ``blocking_pct``,
    ``blocking_steps``, ``follow_distance_m`` (mean), ``in_band_pct``,
    ``path_length_m``, ``steps``.
    """
    blocked = blocking_steps(traj)
    dist = following_distances(traj)
    lo, hi = band
    n = max(traj.length, 1)
    return {
        "stage": traj.extra.get("stage"),
        "event": traj.event,
        "success": bool(traj.success),
        "crash": traj.event == "collision",
        "blocking_steps": int(blocked.sum()),
        "blocking_pct": 100.0 * float(blocked.sum()) / n,
        "follow_distance_m": float(dist.mean()) if dist.size else math.nan,
        "in_band_pct": 100.0 * float(((dist >= lo) & (dist <= hi)).mean()) if dist.size else 0.0,
        "path_length_m": float(step_lengths(traj.poses).sum()),
        "steps": traj.length,
    }


def warehouse_summary(trajectories: Sequence[Trajectory], **kwargs) -> dict:
    """Means over episodes of :func:`warehouse_episode_metrics` (the warehouse's extra keys).

    Returns ``blocking_pct`` (the mean over episodes of the % of time blocking:
    the paper's "Avg % blocking"), ``blocking_episodes_pct`` (episodes with a
    blocking step, with its 95% Wilson interval ``blocking_episodes_pct_ci``
    and count ``blocking_episodes_pct_n``), ``blocking_steps`` (in all
    episodes), ``follow_distance_m``, ``in_band_pct`` and ``path_all_m`` (the
    mean path over *all* episodes: a follow episode's path is what the robot
    drove in its fixed duration). Success, crashes and the rest are
    :func:`~xain_verify.sim.metrics.summarize`'s.
    """
    per = [warehouse_episode_metrics(t, **kwargs) for t in trajectories]
    if not per:
        raise ValueError("no trajectories to summarize")

    def mean(key):
        vals = [m[key] for m in per if not (isinstance(m[key], float) and math.isnan(m[key]))]
        return float(np.mean(vals)) if vals else math.nan

    n = len(per)
    k = sum(m["blocking_steps"] > 0 for m in per)
    lo, hi = wilson_interval(k, n)
    return {
        "blocking_pct": mean("blocking_pct"),
        "blocking_episodes_pct": 100.0 * k / n,
        "blocking_episodes_pct_ci": [100.0 * lo, 100.0 * hi],
        "blocking_episodes_pct_n": k,
        "blocking_steps": int(sum(m["blocking_steps"] for m in per)),
        "follow_distance_m": mean("follow_distance_m"),
        "in_band_pct": mean("in_band_pct"),
        "path_all_m": mean("path_length_m"),
    }


#: The warehouse's columns for :func:`~xain_verify.sim.metrics.format_table`.
COLUMNS = [
    ("blocking_pct", f"% time <= {IN_FRONT_M:.2f} m in front", "{:.2f}"),
    ("blocking_episodes_pct", "episodes in front", "rate"),
    ("follow_distance_m", "follow dist. (m)", "{:.2f}"),
    ("in_band_pct", "% in band", "{:.0f}"),
    ("path_all_m", "path, all (m)", "{:.2f}"),
]
