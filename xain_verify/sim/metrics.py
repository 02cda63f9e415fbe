"""Navigation metrics from recorded trajectories (the XAI-N paper's Table I and more).

Everything here is a pure function of :class:`Trajectory` records (poses,
actions, rewards, the final event), so a metric can be checked on a
hand-made trajectory. Every rate comes with a 95% Wilson score interval
(:func:`wilson_interval`), printed ``86% [78, 91]``. Definitions:

Turn sign
    Each action maps to +1 if it turns left (schema tag ``left``), -1 if it
    turns right (tag ``right``), else 0.
Oscillation (the window-5 detector of the paper's public code)
    A window of five consecutive signs ``s0..s4`` oscillates when
    ``s0 == s1``, ``s3 == s4``, ``s0 == -s3`` and ``s0 != 0``.
    *Oscillation %* is the share of episodes with at least one such window
    (the paper: the expert "oscillated during every run"). Its extent, over
    the steps that lie inside some flagged window, is given four ways, each
    averaged over the episodes that oscillate: *length* (metres driven, the
    paper's "average cumulative of 1.33 m"), *steps*, *seconds*, and
    *radians reversed* (the heading change of the flagged steps that are
    reversals, below). An oscillation on the spot has length 0 m but not 0
    steps or 0 rad.
Reversal, reversals per minute, dither
    A step is a *reversal* when its turn sign is non-zero and opposite to the
    last non-zero sign before it (straight steps in between do not reset
    it). *Reversals per minute* is their number over the episode's duration.
    Pure left/right alternation (LRLRL), which the window-5 rule never flags
    because it needs two equal signs on each side, reverses at every step:
    600 per minute at 10 Hz. A *dither* is a run of at least
    ``DITHER_MIN_REVERSALS`` (3) consecutive turning steps that are all
    reversals; *dither %* is the share of episodes with one.
Stuck
    The episode ends without reaching the goal, lasts at least
    ``STUCK_WINDOW_S`` (10 s), and during its last 10 s the robot never gets
    farther than ``STUCK_RADIUS_M`` (0.5 m) from where it was at the start of
    those 10 s. Rotation is allowed, so dithering on the spot until the
    timeout is stuck. A collision ends "without the goal" too: a robot that
    sat dithering for 10 s until a pedestrian walked into it is stuck and
    crashed. Why these values: 0.5 m is about one robot length
    (0.51 m), less than any gap a detour needs; in 10 s even the slow
    actions (0.5 m/s) cover 5 m, ten times the radius, so a robot that is
    still making its way (or waiting a few seconds for a pedestrian) is not
    stuck, while 10 s is a fifth of the 50 s step budget, so a robot stuck
    for the last fifth of its episode is caught.
Freeze
    A freeze event is a run of at least ``FREEZE_STEPS`` (20 = 2 s)
    consecutive steps in which the robot moves less than ``FREEZE_EPS_M``
    (1 mm) and turns less than ``FREEZE_EPS_RAD`` per step, while farther
    than the goal tolerance from the goal. Rotating on the spot is therefore
    not freezing (the paper's freezing fix replaces stops by rotations).
    *% freeze* is the share of episodes with a freeze event.
Freezing (public env)
    The paper's public env counts every episode that ends at neither the goal
    nor a collision as "freezing", that is, every timeout; *% freezing* is
    that share, under that name. A robot that dithers until the timeout is
    "freezing" there although it never stands still (and is *stuck* here).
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
    "COLUMNS_NARROW",
    "DITHER_MIN_REVERSALS",
    "NARROW_FOOTNOTE",
    "OSCILLATION_WINDOW",
    "STUCK_RADIUS_M",
    "STUCK_WINDOW_S",
    "TABLE_I",
    "Trajectory",
    "episode_metrics",
    "format_table",
    "freeze_events",
    "oscillation_flags",
    "step_lengths",
    "stuck_start",
    "summarize",
    "turn_signs",
]

OSCILLATION_WINDOW = 5
FREEZE_STEPS = 20
FREEZE_EPS_M = 1e-3
FREEZE_EPS_RAD = 1e-3
STUCK_WINDOW_S = 10.0
STUCK_RADIUS_M = 0.5
DITHER_MIN_REVERSALS = 3
_Z95 = 1.959963984540054  # two-sided 95% normal quantile


@dataclass(kw_only=True)
class Trajectory:
    """One recorded episode (what :func:`~xain_verify.sim.rollout.run_episodes` returns).

    Attributes
    ----------
    actions : ndarray of shape (T,)
    rewards : ndarray of shape (T,)
    event : str or None
        How the episode ended: ``"goal"``, ``"collision"``, ``"timeout"`` for
        CrowdNav, ``"truncated"`` / ``"terminated"`` for envs without an
        event, None if it was cut short by the recorder.
    success : bool, optional
        Whether it counts as a success; by default ``event == "goal"``.
    poses : ndarray of shape (T + 1, 3), optional
        Robot ``x, y, heading`` from the reset to the last step; every
        navigation metric needs them.
    goal : ndarray of shape (2,), optional
    pedestrians : ndarray of shape (T + 1, n, 3), optional
        Pedestrian ``x, y, walking direction`` at every step.
    states : ndarray of shape (T, n_features), optional
        The observations the actions were taken in.
    layout : Layout, optional
        The episode's world (for plots).
    labels : ndarray of shape (T, n_actions), optional
        A privileged teacher's log-probabilities at every step (``run_episodes(labeller=...)``).
    dt : float
        Control step (s).
    goal_tolerance : float
        Distance (m) at which the goal counts as reached.
    scenario : str
    seed : int or None
    """

    actions: np.ndarray
    rewards: np.ndarray
    event: str | None = None
    success: bool | None = None
    poses: np.ndarray | None = None
    goal: np.ndarray | None = None
    pedestrians: np.ndarray | None = None
    states: np.ndarray | None = None
    layout: object = None
    labels: np.ndarray | None = None
    dt: float = 0.1
    goal_tolerance: float = 0.3
    scenario: str = ""
    seed: int | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.actions = np.asarray(self.actions, int).reshape(-1)
        self.rewards = np.asarray(self.rewards, float).reshape(-1)
        if self.success is None:
            self.success = self.event == "goal"
        if self.goal is not None:
            self.goal = np.asarray(self.goal, float).reshape(2)
        if len(self.actions) != len(self.rewards):
            raise ValueError(
                f"a trajectory needs one reward per action, got "
                f"{len(self.actions)} actions and {len(self.rewards)} rewards"
            )
        if self.poses is not None:
            self.poses = np.asarray(self.poses, float).reshape(-1, 3)
            if len(self.poses) != len(self.actions) + 1:
                raise ValueError(
                    f"a trajectory needs T + 1 poses for T actions and rewards, got "
                    f"{len(self.poses)}, {len(self.actions)}, {len(self.rewards)}"
                )

    @property
    def length(self) -> int:
        """Steps taken."""
        return len(self.actions)

    @property
    def ret(self) -> float:
        """Undiscounted return."""
        return float(self.rewards.sum())


def wilson_interval(successes: int, n: int, *, z: float = _Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate ``successes / n``, as fractions.

    ``(0.0, 1.0)`` when ``n == 0``. Unlike the normal approximation it stays
    inside [0, 1] and is not empty at 0% or 100% (3 of 3 gives [44%, 100%]).
    """
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # The bounds are exact at 0 and n, where rounding would leave the rate outside.
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


def format_rate(pct: float, interval) -> str:
    """``86% [78, 91]``: a percentage and its interval (in percent)."""
    if pct is None or (isinstance(pct, float) and math.isnan(pct)):
        return "-"
    lo, hi = interval
    return f"{pct:.0f}% [{lo:.0f}, {hi:.0f}]"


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


def steps_in_flagged_windows(signs: np.ndarray) -> np.ndarray:
    """Boolean mask of the steps that lie inside some flagged window."""
    flags = oscillation_flags(signs)
    mask = np.zeros(len(signs), bool)
    for k in range(OSCILLATION_WINDOW):
        mask[k : k + len(flags)] |= flags
    return mask


def reversal_steps(signs: np.ndarray) -> np.ndarray:
    """Boolean mask of the steps whose turn is opposite to the last non-zero turn before them."""
    s = np.asarray(signs, int)
    out = np.zeros(len(s), bool)
    last = 0
    for k, v in enumerate(s):
        if v:
            out[k] = v == -last
            last = v
    return out


def dither_steps(signs: np.ndarray, *, min_reversals: int = DITHER_MIN_REVERSALS) -> np.ndarray:
    """Boolean mask of the turning steps in runs of at least ``min_reversals`` reversals in a row.

    Straight steps inside a run neither break nor extend it; the turn that
    the first reversal reverses belongs to the run too.
    """
    s = np.asarray(signs, int)
    rev = reversal_steps(s)
    turning = np.flatnonzero(s)
    mask = np.zeros(len(s), bool)
    run: list[int] = []
    for i, k in enumerate([*turning, -1]):
        if k >= 0 and rev[k]:
            run.append(k)
            continue
        if len(run) >= min_reversals:
            first = turning[i - len(run) - 1]  # the turn the run starts by reversing
            mask[[first, *run]] = True
        run = []
    return mask


def step_lengths(poses: np.ndarray) -> np.ndarray:
    """Distance travelled at each step, shape ``(T,)``."""
    d = np.diff(np.asarray(poses, float)[:, :2], axis=0)
    return np.hypot(d[:, 0], d[:, 1])


def heading_changes(poses: np.ndarray) -> np.ndarray:
    """Absolute heading change at each step (rad, wrapped to [0, pi]), shape ``(T,)``."""
    return np.abs((np.diff(np.asarray(poses, float)[:, 2]) + math.pi) % (2 * math.pi) - math.pi)


def oscillation_length(traj: Trajectory, schema) -> float:
    """Metres travelled during the steps inside flagged oscillation windows."""
    mask = steps_in_flagged_windows(turn_signs(traj.actions, schema))
    return float(step_lengths(traj.poses)[mask].sum())


def stuck_start(
    traj: Trajectory, *, window_s: float = STUCK_WINDOW_S, radius_m: float = STUCK_RADIUS_M
) -> int | None:
    """Index of the pose where the final stuck window starts, or None if not stuck.

    Stuck: not a success, at least ``window_s`` long, and every pose of the
    last ``window_s`` seconds within ``radius_m`` of the window's first pose.
    """
    steps = round(window_s / traj.dt)
    if traj.success or traj.length < steps:
        return None
    start = traj.length - steps
    p = traj.poses[start:, :2]
    return start if float(np.hypot(*(p - p[0]).T).max()) < radius_m else None


def freeze_events(
    traj: Trajectory,
    *,
    min_steps: int = FREEZE_STEPS,
    eps_m: float = FREEZE_EPS_M,
    eps_rad: float = FREEZE_EPS_RAD,
) -> list[tuple[int, int]]:
    """Runs ``[start, stop)`` of at least ``min_steps`` immobile steps away from the goal."""
    p = traj.poses
    away = np.hypot(*(p[1:, :2] - traj.goal).T) > traj.goal_tolerance
    still = (step_lengths(p) < eps_m) & (heading_changes(p) < eps_rad) & away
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
    ``crash``, ``success``, ``timeout``, ``freezing_public``, ``stuck``,
    ``freeze``, ``oscillation``, ``dither``; ``oscillation_length_m``,
    ``oscillation_steps``, ``oscillation_s``, ``oscillation_reversed_rad``,
    ``reversals``, ``reversals_per_min``, ``path_length_m``, ``time_s``; with
    pedestrians also ``min_pedestrian_distance_m``, the smallest distance
    between the robot's centre and a pedestrian's centre.
    """
    steps = max(traj.length, 1)
    signs = turn_signs(traj.actions, schema)
    osc = steps_in_flagged_windows(signs)
    rev = reversal_steps(signs)
    minutes = traj.length * traj.dt / 60.0
    crash = traj.event == "collision"
    out = {
        "steps": traj.length,
        "event": traj.event,
        "return": traj.ret,
        "reward_per_step": traj.ret / steps,
        "crash": crash,
        "success": bool(traj.success),
        "timeout": traj.event == "timeout",
        "freezing_public": not traj.success and not crash,
        "stuck": stuck_start(traj) is not None,
        "freeze": bool(freeze_events(traj)),
        "oscillation": bool(osc.any()),
        "dither": bool(dither_steps(signs).any()),
        "oscillation_length_m": float(step_lengths(traj.poses)[osc].sum()),
        "oscillation_steps": int(osc.sum()),
        "oscillation_s": float(osc.sum() * traj.dt),
        "oscillation_reversed_rad": float(heading_changes(traj.poses)[osc & rev].sum()),
        "reversals": int(rev.sum()),
        "reversals_per_min": float(rev.sum() / minutes) if minutes else 0.0,
        "path_length_m": float(step_lengths(traj.poses).sum()),
        "time_s": traj.length * traj.dt,
    }
    if traj.pedestrians is not None and traj.pedestrians.size:
        gaps = np.hypot(*(traj.pedestrians[..., :2] - traj.poses[:, None, :2]).transpose(2, 0, 1))
        out["min_pedestrian_distance_m"] = float(gaps.min())
    return out


#: Rates of the summary: summary key -> per-episode flag.
RATES = {
    "crash_pct": "crash",
    "success_pct": "success",
    "stuck_pct": "stuck",
    "freezing_public_pct": "freezing_public",
    "freeze_pct": "freeze",
    "timeout_pct": "timeout",
    "oscillation_pct": "oscillation",
    "dither_pct": "dither",
}


def summarize(trajectories: Sequence[Trajectory], schema=None) -> dict:
    """Summary of a set of episodes: the one summary of every rollout.

    Parameters
    ----------
    trajectories : sequence of Trajectory
    schema : Schema, optional
        Give it (with trajectories that have poses) for the navigation
        metrics; without it only the generic keys are computed.

    Returns
    -------
    dict
        Always ``episodes``, ``mean_return``, ``success_rate``,
        ``mean_length`` and ``events`` (counts per end event). With a schema
        also the Table-I keys: ``reward_per_step``, the rates of
        :data:`RATES` in percent (``crash_pct``, ``success_pct``,
        ``stuck_pct``, ``freezing_public_pct``, ``freeze_pct``,
        ``timeout_pct``, ``oscillation_pct``, ``dither_pct``), each with its
        95% Wilson interval ``<key>_ci = [low, high]`` in percent and its
        count ``<key>_n``; ``oscillation_length_m``, ``oscillation_steps``,
        ``oscillation_s``, ``oscillation_reversed_rad`` (over oscillating
        episodes); ``reversals_per_min`` (over all); ``path_length_m`` and
        ``time_to_goal_s`` (over successful episodes); NaN where a mean is
        over no episode.
    """
    if not trajectories:
        raise ValueError("no trajectories to summarize")
    events: dict[str, int] = {}
    for t in trajectories:
        events[str(t.event)] = events.get(str(t.event), 0) + 1
    out = {
        "episodes": len(trajectories),
        "mean_return": float(np.mean([t.ret for t in trajectories])),
        "success_rate": float(np.mean([bool(t.success) for t in trajectories])),
        "mean_length": float(np.mean([t.length for t in trajectories])),
        "events": dict(sorted(events.items())),
    }
    if schema is None:
        return out
    per = [episode_metrics(t, schema) for t in trajectories]
    n = len(per)

    def mean_over(key, where=None):
        vals = [m[key] for m in per if where is None or m[where]]
        return float(np.mean(vals)) if vals else math.nan

    out["reward_per_step"] = mean_over("reward_per_step")
    for key, flag in RATES.items():
        k = sum(bool(m[flag]) for m in per)
        lo, hi = wilson_interval(k, n)
        out[key] = 100.0 * k / n
        out[f"{key}_ci"] = [100.0 * lo, 100.0 * hi]
        out[f"{key}_n"] = k
    for key in (
        "oscillation_length_m",
        "oscillation_steps",
        "oscillation_s",
        "oscillation_reversed_rad",
    ):
        out[key] = mean_over(key, "oscillation")
    out["reversals_per_min"] = mean_over("reversals_per_min")
    out["path_length_m"] = mean_over("path_length_m", "success")
    out["time_to_goal_s"] = mean_over("time_s", "success")
    return out


#: Columns of :func:`format_table`: key, title, format (``"rate"`` = with interval).
COLUMNS = [
    ("reward_per_step", "reward/step", "{:.3f}"),
    ("crash_pct", "crash", "rate"),
    ("freeze_pct", "still 2 s", "rate"),
    ("freezing_public_pct", "timeouts (paper's freezing)", "rate"),
    ("stuck_pct", "stuck", "rate"),
    ("oscillation_pct", "oscillation", "rate"),
    ("oscillation_length_m", "osc. length (m)", "{:.2f}"),
    ("oscillation_s", "osc. (s)", "{:.1f}"),
    ("oscillation_reversed_rad", "osc. reversed (rad)", "{:.2f}"),
    ("reversals_per_min", "reversals/min", "{:.0f}"),
    ("dither_pct", "dither", "rate"),
    ("path_length_m", "path (m)", "{:.2f}"),
    ("success_pct", "success", "rate"),
    ("time_to_goal_s", "time to goal (s)", "{:.1f}"),
]


def format_cell(summary: dict, key: str, fmt: str) -> str:
    """One table cell: ``-`` for a mean over nothing, ``86% [78, 91]`` for a rate."""
    v = summary.get(key)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if fmt == "rate":
        return format_rate(v, summary[f"{key}_ci"])
    return fmt.format(v)


#: Table I: the paper's columns, then stuck and success. The paper's "% freeze" is the
#: public env's count of timeouts (every episode ending at neither goal nor collision),
#: named for what it counts; Table II adds the stricter measures next to it. No title
#: says "freezing" or "blocking" alone: those are spec names, and a certified tree can
#: still time out (docs/metrics.md).
TABLE_I = [
    ("reward_per_step", "reward/step", "{:.3f}"),
    ("crash_pct", "% crash", "rate"),
    ("freezing_public_pct", "% timeouts (the paper's freezing count)", "rate"),
    ("oscillation_pct", "oscillation %", "rate"),
    ("oscillation_length_m", "avg osc. length (m)", "{:.2f}"),
    ("path_length_m", "path length (m)", "{:.2f}"),
    ("stuck_pct", "% stuck", "rate"),
    ("success_pct", "% success", "rate"),
]

#: The columns of a terminal table that fits 100 columns (``eval`` without ``--wide``);
#: the footnote says what the starred title means and where the other metrics are.
COLUMNS_NARROW = [
    ("reward_per_step", "reward/step", "{:.3f}"),
    ("crash_pct", "crash", "rate"),
    ("freezing_public_pct", "timeouts*", "rate"),
    ("stuck_pct", "stuck", "rate"),
    ("success_pct", "success", "rate"),
]
NARROW_FOOTNOTE = (
    "* timeouts: neither goal nor collision within the step limit (the paper's freezing\n"
    "  count; not the `freezing` spec: docs/metrics.md).\n"
    "--wide: every metric; --json FILE: per episode."
)


def format_table(rows: dict, *, columns=None, first: str = "policy") -> str:
    """Plain-text table: one row per name, one column per metric (default :data:`COLUMNS`).

    A key may be a ``(group, name)`` pair: the rows of a group follow a line
    with the group's name and are indented, so that ``world: policy`` names
    do not widen the table.
    """
    columns = COLUMNS if columns is None else columns
    header = [first, "n" if len(columns) < len(COLUMNS) else "episodes"]
    header += [title for _, title, _ in columns]
    groups, body = [], []
    for key, s in rows.items():
        group, name = key if isinstance(key, tuple) else (None, key)
        groups.append(group)
        name = name if group is None else f"  {name}"
        body.append([name, str(s["episodes"]), *(format_cell(s, k, fmt) for k, _, fmt in columns)])
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]

    def line(r):
        cells = zip(r, widths, strict=True)
        return "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(cells))

    lines = [line(header), "  ".join("-" * w for w in widths)]
    for k, r in enumerate(body):
        if groups[k] is not None and (k == 0 or groups[k] != groups[k - 1]):
            lines.append(f"{groups[k]}:")
        lines.append(line(r))
    return "\n".join(lines)
