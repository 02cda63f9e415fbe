"""Table-I metrics on hand-made trajectories."""

import math

import numpy as np
import pytest

from xain_verify import load_schema
from xain_verify.sim.metrics import (
    Trajectory,
    format_table,
    freeze_events,
    oscillation_flags,
    oscillation_length,
    oscillation_steps,
    summarize,
    turn_signs,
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
    mask = oscillation_steps(turn_signs(actions, SCHEMA))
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
    assert "osc. length (m)" in table and "33%" in table and "5.00" in table


def test_trajectory_shapes_are_checked():
    with pytest.raises(ValueError, match="T \\+ 1 poses"):
        Trajectory(
            poses=np.zeros((3, 3)), actions=[1, 2, 3], rewards=[0, 0, 0], event=None, goal=[0, 0]
        )
