"""Table-I metrics on hand-made trajectories."""

import math

import numpy as np
import pytest

from xain_verify import load_schema
from xain_verify.sim.metrics import (
    STUCK_RADIUS_M,
    Trajectory,
    dither_steps,
    episode_metrics,
    format_rate,
    format_table,
    freeze_events,
    oscillation_flags,
    oscillation_length,
    reversal_steps,
    steps_in_flagged_windows,
    stuck_start,
    summarize,
    turn_signs,
    wilson_interval,
)

SCHEMA = load_schema("crowdnav")
FL, RL, F, S, FR, RR = range(6)  # the paper's first six actions


def _straight(n_steps, step=0.1, event="goal", goal=None):
    x = np.arange(n_steps + 1) * step
    poses = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    goal = [x[-1], 0.0] if goal is None else goal
    return Trajectory(
        poses=poses,
        actions=np.full(n_steps, F),
        rewards=np.full(n_steps, 0.02),
        event=event,
        goal=goal,
    )


def test_turn_signs_follow_the_schema_tags():
    assert turn_signs(range(10), SCHEMA).tolist() == [1, 1, 0, 0, -1, -1, 1, 1, -1, -1]


@pytest.mark.parametrize(
    ("signs", "flags"),
    [
        ([1, 1, 0, -1, -1], [True]),
        ([-1, -1, 1, 1, 1], [True]),  # s2 is free
        ([1, 1, 0, 1, 1], [False]),
        ([0, 0, 0, 0, 0], [False]),
        ([1, 0, 0, -1, -1], [False]),
        ([1, 1, 0, -1, 0], [False]),
        ([1, 1], []),
        ([1, 1, 1, -1, -1, -1, -1], [True, True, False]),
    ],
)
def test_window_five_detector(signs, flags):
    assert oscillation_flags(np.array(signs)).tolist() == flags


def test_oscillation_length_counts_steps_inside_flagged_windows():
    # Actions: 3 straight, then L L F R R (one flagged window), then 3 straight.
    actions = [F, F, F, FL, FL, F, FR, FR, F, F, F]
    mask = steps_in_flagged_windows(turn_signs(actions, SCHEMA))
    assert mask.tolist() == [False] * 3 + [True] * 5 + [False] * 3
    # Step k moves (k + 1) cm, so the flagged steps 3..7 cover 4+5+6+7+8 cm.
    lengths = np.arange(1, 12) / 100.0
    x = np.concatenate([[0.0], np.cumsum(lengths)])
    traj = Trajectory(
        poses=np.column_stack([x, 0 * x, 0 * x]),
        actions=actions,
        rewards=np.zeros(11),
        event="goal",
        goal=[x[-1], 0],
    )
    assert oscillation_length(traj, SCHEMA) == pytest.approx(0.30)


def test_freeze_needs_twenty_still_steps_and_rotation_is_not_freezing():
    def traj(still_steps, action):
        moving = np.column_stack([np.arange(6) * 0.1, np.zeros(6), np.zeros(6)])
        heading = np.arange(1, still_steps + 1) * (0.1 if action == RL else 0.0)
        still = np.column_stack([np.full(still_steps, 0.5), np.zeros(still_steps), heading])
        poses = np.vstack([moving, still])
        n = len(poses) - 1
        return Trajectory(
            poses=poses,
            actions=[F] * 5 + [action] * (n - 5),
            rewards=np.zeros(n),
            event="timeout",
            goal=[5.0, 0.0],
        )

    assert freeze_events(traj(20, S)) == [(5, 25)]
    assert freeze_events(traj(19, S)) == []
    assert freeze_events(traj(30, RL)) == []
    # Standing still at the goal is not freezing.
    at_goal = traj(25, S)
    at_goal.goal = np.array([0.5, 0.1])
    assert freeze_events(at_goal) == []


def test_summary_matches_hand_computation():
    success = _straight(50)  # 5 m in 5 s, reward 0.02 a step
    crash = Trajectory(
        poses=np.zeros((11, 3)),
        actions=[FL, FL, S, RR, RR, S, S, S, S, S],
        rewards=[0.0] * 9 + [-20.0],
        event="collision",
        goal=[3.0, 0.0],
    )
    frozen = Trajectory(
        poses=np.zeros((31, 3)),
        actions=[S] * 30,
        rewards=np.zeros(30),
        event="timeout",
        goal=[3.0, 0.0],
    )
    s = summarize([success, crash, frozen], SCHEMA)
    assert s["episodes"] == 3
    assert s["reward_per_step"] == pytest.approx((0.02 + -2.0 + 0.0) / 3)
    assert s["crash_pct"] == pytest.approx(100 / 3)
    assert s["freeze_pct"] == pytest.approx(100 / 3)
    assert s["timeout_pct"] == pytest.approx(100 / 3)
    assert s["success_pct"] == pytest.approx(100 / 3)
    assert s["oscillation_pct"] == pytest.approx(100 / 3)
    assert s["oscillation_length_m"] == 0.0  # it oscillated on the spot
    assert s["path_length_m"] == pytest.approx(5.0)
    assert s["time_to_goal_s"] == pytest.approx(5.0)

    none_ok = summarize([crash], SCHEMA)
    assert math.isnan(none_ok["path_length_m"]) and math.isnan(none_ok["time_to_goal_s"])
    table = format_table({"tree": s})
    assert "osc. length (m)" in table and "33% [6, 79]" in table and "5.00" in table


def test_trajectory_shapes_are_checked():
    with pytest.raises(ValueError, match="T \\+ 1 poses"):
        Trajectory(
            poses=np.zeros((3, 3)), actions=[1, 2, 3], rewards=[0, 0, 0], event=None, goal=[0, 0]
        )


def _spin(actions, *, event="timeout", start=(0.0, 0.0), w=1.0):
    """On-the-spot turning: each action turns by its sign * w * 0.1 rad."""
    signs = turn_signs(actions, SCHEMA)
    heading = np.concatenate([[0.0], np.cumsum(signs * w * 0.1)])
    poses = np.column_stack(
        [np.full(len(heading), start[0]), np.full(len(heading), start[1]), heading]
    )
    return Trajectory(
        poses=poses, actions=actions, rewards=np.zeros(len(actions)), event=event, goal=[5.0, 0.0]
    )


def test_stuck_rotation_is_stuck_and_public_freezing_but_not_freeze():
    # 5 s of driving, then 15 s of rotating left and right (three steps each) until the timeout.
    drive = _straight(50, event="timeout", goal=[9.0, 0.0])
    spin = _spin([RL, RL, RL, RR, RR, RR] * 25, start=(5.0, 0.0))
    poses = np.vstack([drive.poses, spin.poses[1:]])
    traj = Trajectory(
        poses=poses,
        actions=[*drive.actions, *spin.actions],
        rewards=np.zeros(200),
        event="timeout",
        goal=[9.0, 0.0],
    )
    m = episode_metrics(traj, SCHEMA)
    assert m["stuck"] and m["freezing_public"] and m["timeout"]
    assert not m["freeze"]  # it never stands still
    assert stuck_start(traj) == 100  # the last 10 s
    # Every flagged step is on the spot: 0 m, but steps, seconds and radians show it.
    assert m["oscillation"] and m["oscillation_length_m"] == 0.0
    assert m["oscillation_steps"] == 150 and m["oscillation_s"] == pytest.approx(15.0)
    # Each switch of direction (49 of them) reverses 0.1 rad at its first step.
    assert m["reversals"] == 49
    assert m["oscillation_reversed_rad"] == pytest.approx(0.1 * 49)
    # The same spin that reaches the goal at the end, or one that lasts under 10 s, is not stuck.
    assert (
        stuck_start(
            Trajectory(
                poses=poses,
                actions=traj.actions,
                rewards=traj.rewards,
                event="goal",
                goal=[9.0, 0.0],
            )
        )
        is None
    )
    assert stuck_start(_spin([RL, RR] * 40)) is None
    # Drifting farther than STUCK_RADIUS_M within the window is not stuck.
    drift = _straight(100, step=1.01 * STUCK_RADIUS_M / 100, event="timeout", goal=[9.0, 0.0])
    assert stuck_start(drift) is None
    creep = _straight(100, step=0.99 * STUCK_RADIUS_M / 100, event="timeout", goal=[9.0, 0.0])
    assert stuck_start(creep) == 0


def test_lrlrl_dither_escapes_window_five_but_not_reversals():
    actions = [RL, RR] * 25  # 5 s of pure alternation
    traj = _spin(actions)
    signs = turn_signs(actions, SCHEMA)
    assert not oscillation_flags(signs).any()  # the paper's rule misses it
    assert reversal_steps(signs).tolist() == [False] + [True] * 49
    assert dither_steps(signs).all()
    m = episode_metrics(traj, SCHEMA)
    assert not m["oscillation"] and m["dither"]
    assert m["reversals"] == 49 and m["reversals_per_min"] == pytest.approx(49 / (5 / 60))
    # Straight steps between the turns do not break the alternation...
    assert dither_steps(turn_signs([FL, F, FR, F, FL, F, FR], SCHEMA)).tolist() == [
        True,
        False,
        True,
        False,
        True,
        False,
        True,
    ]
    # ... and two reversals in a row are not yet a dither.
    assert not dither_steps(turn_signs([FL, FR, FL, F, F], SCHEMA)).any()
    assert not dither_steps(turn_signs([FL, FL, FR, FR, FL, FL], SCHEMA)).any()


def test_clean_run_has_no_failure_metric():
    traj = _straight(60)
    m = episode_metrics(traj, SCHEMA)
    for flag in ("stuck", "freeze", "freezing_public", "crash", "oscillation", "dither"):
        assert not m[flag], flag
    assert m["success"] and m["reversals"] == 0 and m["reversals_per_min"] == 0.0
    assert m["oscillation_steps"] == 0 and m["oscillation_reversed_rad"] == 0.0
    # A clean run that times out far from the goal is public "freezing", not stuck.
    long = _straight(200, event="timeout", goal=[50.0, 0.0])
    m = episode_metrics(long, SCHEMA)
    assert m["freezing_public"] and not m["stuck"]


@pytest.mark.parametrize(
    ("k", "n", "interval"),
    [
        (0, 10, (0.0, 27.75)),
        (10, 10, (72.25, 100.0)),
        (43, 50, (73.81, 93.05)),
        (1, 2, (9.45, 90.55)),
    ],
)
def test_wilson_interval_matches_published_values(k, n, interval):
    lo, hi = wilson_interval(k, n)
    assert (100 * lo, 100 * hi) == pytest.approx(interval, abs=0.01)
    assert lo <= k / n <= hi


def test_rates_carry_intervals_in_the_summary_and_the_table():
    s = summarize([_straight(10)] * 43 + [_spin([RL, RR] * 60)] * 7, SCHEMA)
    assert s["success_pct"] == 86.0 and s["success_pct_n"] == 43
    assert s["success_pct_ci"] == pytest.approx([73.81, 93.05], abs=0.01)
    assert format_rate(s["success_pct"], s["success_pct_ci"]) == "86% [74, 93]"
    assert s["stuck_pct"] == 14.0 and s["dither_pct"] == 14.0 and s["oscillation_pct"] == 0.0
    assert "86% [74, 93]" in format_table({"p": s})
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_summary_without_schema_is_the_generic_rollout_summary():
    s = summarize([_straight(10), _spin([RL, RR] * 10)])
    assert s == {
        "episodes": 2,
        "mean_return": pytest.approx(0.1),
        "success_rate": 0.5,
        "mean_length": 15.0,
        "events": {"goal": 1, "timeout": 1},
    }
