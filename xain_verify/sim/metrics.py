"""Navigation metrics from recorded trajectories (the XAI-N paper's Table I).

Everything here is a pure function of :class:`Trajectory` records (poses,
actions, rewards, the final event), so a metric can be checked on a
hand-made trajectory. Definitions:

Oscillation (the window-5 detector of the paper's public code)
    Each action maps to +1 if it turns left (schema tag ``left``), -1 if it
    turns right (tag ``right``), else 0. A window of five consecutive signs
    ``s0..s4`` oscillates when ``s0 == s1``, ``s3 == s4``, ``s0 == -s3`` and
    ``s0 != 0``. *Oscillation %* is the share of episodes with at least one
    such window (the paper: the expert "oscillated during every run").
    *Oscillation length* is the distance travelled during the steps that lie
    inside some flagged window, summed over the episode and averaged over
    the episodes that oscillate (the paper: "an average cumulative of 1.33 m
    in those rare instances where it does occur").
Freeze
    A freeze event is a run of at least ``FREEZE_STEPS`` (20 = 2 s)
    consecutive steps in which the robot moves less than ``FREEZE_EPS_M``
    (1 mm) and turns less than ``FREEZE_EPS_RAD`` per step, while farther
    than the goal tolerance from the goal. Rotating on the spot is therefore
    not freezing (the paper's freezing fix replaces stops by rotations).
    *% freeze* is the share of episodes with a freeze event. The public env
    instead counts every episode that ends neither at the goal nor in a
    collision as freezing; that number is reported separately as *% timeout*.
Reward per timestep
    The mean over episodes of (episode return / episode steps).
Path length, time to goal
    Means over the successful episodes only (NaN when there are none):
    distance travelled and ``steps * dt``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "FREEZE_EPS_M",
    "FREEZE_EPS_RAD",
    "FREEZE_STEPS",
    "OSCILLATION_WINDOW",
    "Trajectory",
    "episode_metrics",
    "format_table",
    "freeze_events",
    "oscillation_flags",
    "oscillation_length",
    "oscillation_steps",
    "step_lengths",
    "summarize",
    "turn_signs",
    "window_oscillates",
]

OSCILLATION_WINDOW = 5
FREEZE_STEPS = 20
FREEZE_EPS_M = 1e-3
FREEZE_EPS_RAD = 1e-3


@dataclass
class Trajectory:
    """One recorded episode.

    Attributes
    ----------
    poses : ndarray of shape (T + 1, 3)
        Robot ``x, y, heading`` from the reset to the last step.
    actions : ndarray of shape (T,)
    rewards : ndarray of shape (T,)
    event : {"goal", "collision", "timeout"} or None
        How the episode ended (None if it was cut short by the recorder).
    goal : ndarray of shape (2,)
    pedestrians : ndarray of shape (T + 1, n, 3), optional
    dt : float
        Control step (s).
    goal_tolerance : float
        Distance (m) at which the goal counts as reached.
    """

    poses: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    event: str | None
    goal: np.ndarray
    pedestrians: np.ndarray | None = None
    dt: float = 0.1
    goal_tolerance: float = 0.3
    scenario: str = ""
    seed: int | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.poses = np.asarray(self.poses, float).reshape(-1, 3)
        self.actions = np.asarray(self.actions, int).reshape(-1)
        self.rewards = np.asarray(self.rewards, float).reshape(-1)
        self.goal = np.asarray(self.goal, float).reshape(2)
        if len(self.actions) != len(self.rewards) or len(self.poses) != len(self.actions) + 1:
            raise ValueError(
                f"a trajectory needs T + 1 poses for T actions and rewards, got "
                f"{len(self.poses)}, {len(self.actions)}, {len(self.rewards)}"
            )

    @property
    def steps(self) -> int:
        return len(self.actions)


def turn_signs(actions: Iterable[int], schema) -> np.ndarray:
    """+1 for left-turning actions (tag ``left``), -1 for right-turning ones, else 0."""
    table = np.array([int("left" in a.tags) - int("right" in a.tags) for a in schema.actions])
    return table[np.asarray(list(actions), int)]


def window_oscillates(s0, s1, s3, s4):
    """The window-5 rule on signs ``s0, s1, s3, s4`` (``s2`` is free); ints or arrays."""
    return (s0 == s1) & (s3 == s4) & (s0 == -s3) & (s0 != 0)


def oscillation_flags(signs: np.ndarray) -> np.ndarray:
    """Flag every window of five signs that oscillates; ``flags[k]`` covers ``signs[k:k+5]``."""
    s = np.asarray(signs, int)
    n = len(s) - OSCILLATION_WINDOW + 1
    if n <= 0:
        return np.zeros(0, bool)
    return window_oscillates(s[:n], s[1 : n + 1], s[3 : n + 3], s[4 : n + 4])


def oscillation_steps(signs: np.ndarray) -> np.ndarray:
    """Boolean mask of the steps that lie inside some flagged window."""
    flags = oscillation_flags(signs)
    mask = np.zeros(len(signs), bool)
    for k in range(OSCILLATION_WINDOW):
        mask[k : k + len(flags)] |= flags
    return mask


def step_lengths(poses: np.ndarray) -> np.ndarray:
    """Distance travelled at each step, shape ``(T,)``."""
    d = np.diff(np.asarray(poses, float)[:, :2], axis=0)
    return np.hypot(d[:, 0], d[:, 1])


def oscillation_length(traj: Trajectory, schema) -> float:
    """Metres travelled during the steps inside flagged oscillation windows."""
    mask = oscillation_steps(turn_signs(traj.actions, schema))
    return float(step_lengths(traj.poses)[mask].sum())


def freeze_events(
    traj: Trajectory,
    *,
    min_steps: int = FREEZE_STEPS,
    eps_m: float = FREEZE_EPS_M,
    eps_rad: float = FREEZE_EPS_RAD,
) -> list[tuple[int, int]]:
    """Runs ``[start, stop)`` of at least ``min_steps`` immobile steps away from the goal."""
    p = traj.poses
    turn = np.abs((np.diff(p[:, 2]) + math.pi) % (2 * math.pi) - math.pi)
    away = np.hypot(*(p[1:, :2] - traj.goal).T) > traj.goal_tolerance
    still = (step_lengths(p) < eps_m) & (turn < eps_rad) & away
    events, start = [], None
    for k, s in enumerate([*still, False]):
        if s and start is None:
            start = k
        elif not s and start is not None:
            if k - start >= min_steps:
                events.append((start, k))
            start = None
    return events


def episode_metrics(traj: Trajectory, schema) -> dict:
    """The per-episode quantities that :func:`summarize` averages.

    Keys: ``steps``, ``event``, ``return``, ``reward_per_step``, the flags
    ``crash``, ``success``, ``timeout``, ``freeze``, ``oscillation``, and
    ``oscillation_length_m``, ``path_length_m``, ``time_s``; with
    pedestrians also ``min_pedestrian_distance_m``, the smallest distance
    between the robot's centre and a pedestrian's centre.
    """
    steps = max(traj.steps, 1)
    osc = oscillation_length(traj, schema)
    flagged = bool(oscillation_flags(turn_signs(traj.actions, schema)).any())
    out = {
        "steps": traj.steps,
        "event": traj.event,
        "return": float(traj.rewards.sum()),
        "reward_per_step": float(traj.rewards.sum() / steps),
        "crash": traj.event == "collision",
        "success": traj.event == "goal",
        "timeout": traj.event == "timeout",
        "freeze": bool(freeze_events(traj)),
        "oscillation": flagged,
        "oscillation_length_m": osc,
        "path_length_m": float(step_lengths(traj.poses).sum()),
        "time_s": traj.steps * traj.dt,
    }
    if traj.pedestrians is not None and traj.pedestrians.size:
        gaps = np.hypot(*(traj.pedestrians[..., :2] - traj.poses[:, None, :2]).transpose(2, 0, 1))
        out["min_pedestrian_distance_m"] = float(gaps.min())
    return out


def summarize(trajectories: Sequence[Trajectory], schema) -> dict:
    """Table-I summary of a set of episodes.

    Returns
    -------
    dict
        ``episodes``, ``reward_per_step``, ``crash_pct``, ``freeze_pct``,
        ``timeout_pct``, ``oscillation_pct``, ``oscillation_length_m`` (over
        oscillating episodes), ``path_length_m`` and ``time_to_goal_s`` (over
        successful episodes), ``success_pct``; NaN where a mean is over no episode.
    """
    per = [episode_metrics(t, schema) for t in trajectories]
    if not per:
        raise ValueError("no trajectories to summarize")

    def pct(key):
        return 100.0 * float(np.mean([m[key] for m in per]))

    def mean_over(key, where):
        vals = [m[key] for m in per if m[where]]
        return float(np.mean(vals)) if vals else math.nan

    return {
        "episodes": len(per),
        "reward_per_step": float(np.mean([m["reward_per_step"] for m in per])),
        "crash_pct": pct("crash"),
        "freeze_pct": pct("freeze"),
        "timeout_pct": pct("timeout"),
        "oscillation_pct": pct("oscillation"),
        "oscillation_length_m": mean_over("oscillation_length_m", "oscillation"),
        "path_length_m": mean_over("path_length_m", "success"),
        "success_pct": pct("success"),
        "time_to_goal_s": mean_over("time_s", "success"),
    }


_COLUMNS = [
    ("reward_per_step", "reward/step", "{:.3f}"),
    ("crash_pct", "crash", "{:.0f}%"),
    ("freeze_pct", "freeze", "{:.0f}%"),
    ("timeout_pct", "timeout", "{:.0f}%"),
    ("oscillation_pct", "oscillation", "{:.0f}%"),
    ("oscillation_length_m", "osc. length (m)", "{:.2f}"),
    ("path_length_m", "path (m)", "{:.2f}"),
    ("success_pct", "success", "{:.0f}%"),
    ("time_to_goal_s", "time to goal (s)", "{:.1f}"),
]


def format_table(rows: dict[str, dict]) -> str:
    """Plain-text Table I: one row per policy name, one column per metric."""
    header = ["policy", "episodes", *(title for _, title, _ in _COLUMNS)]
    body = []
    for name, s in rows.items():
        cells = [name, str(s["episodes"])]
        for key, _, fmt in _COLUMNS:
            v = s[key]
            cells.append(
                "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)
            )
        body.append(cells)
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    lines = [
        "  ".join(
            c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in [header, *body]
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
