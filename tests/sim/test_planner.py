"""The privileged planner: reaches goals, escapes dead ends, labels through the rollout path."""

import numpy as np
import pytest

from xain_verify import InputError
from xain_verify.sim import CrowdNavEnv
from xain_verify.sim._scene import footprint_clearance
from xain_verify.sim.planner import Planner, _footprint_gaps
from xain_verify.sim.rollout import run_episodes


def _drive(scenario, n, seed=0, **env_kwargs):
    planner = Planner()
    return run_episodes(
        None,
        lambda: CrowdNavEnv(scenario=scenario, **env_kwargs),
        n_episodes=n,
        seed=seed,
        labeller=planner.log_probs,
    )


def test_the_planner_reaches_the_goal_among_pillars():
    episodes = _drive("stage2", 6)
    assert [t.event for t in episodes] == ["goal"] * 6
    # The labels are the rows it acted on: the action is their argmax.
    for t in episodes:
        assert t.labels.shape == (len(t.actions), 6)
        assert np.array_equal(t.labels.argmax(axis=1), t.actions)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_the_planner_escapes_a_u_trap(seed):
    """Started deep inside a U whose back wall hides the goal: it turns round and goes out."""
    (t,) = _drive(f"gen/deadend/{seed}/inside=-0.6,variant=0,walkers=0", 1)
    assert t.event == "goal"
    # It committed to one turn: no rotate-left/rotate-right alternation on the spot.
    rot = t.actions[np.isin(t.actions, (1, 5))]
    assert np.count_nonzero(np.diff(rot) != 0) <= 2


def test_scores_cover_the_env_action_set():
    env = CrowdNavEnv(scenario="stage3", action_set=10)
    env.reset(seed=4)
    planner = Planner()
    s = planner.scores(env)
    assert s.shape == (10,) and np.isfinite(s).all()
    assert (s[6:] == s[:6].min()).all()  # slow variants tie with the worst planned action
    lp = planner.log_probs(env)
    assert np.isclose(np.exp(lp).sum(), 1.0)
    assert planner.act(env) == int(np.argmax(s)) < 6
    env.close()


def test_many_pose_footprint_gaps_match_the_collision_rule():
    rng = np.random.default_rng(0)
    env = CrowdNavEnv(scenario="stage3")
    env.reset(seed=1)
    lay = env.layout
    poses = np.column_stack([rng.uniform(-6, 6, (200, 2)), rng.uniform(-np.pi, np.pi, 200)])
    fast = _footprint_gaps(poses, lay.boxes, lay.circles)
    exact = np.array([footprint_clearance(p, lay.boxes, lay.circles).min() for p in poses])
    assert np.allclose(fast, exact)
    env.close()


def test_a_rollout_needs_a_policy_or_a_labeller():
    with pytest.raises(InputError, match="a policy or a labeller"):
        run_episodes(None, lambda: CrowdNavEnv(), n_episodes=1, seed=0)


def test_the_field_is_kept_for_every_env_labelled_in_turn(monkeypatch):
    """Rollouts label n lockstep envs in turn: each layout's field is built once, not every step."""
    import xain_verify.sim.planner as planner_module

    envs = [CrowdNavEnv(scenario="stage2") for _ in range(4)]
    for k, env in enumerate(envs):
        env.reset(seed=k)
    planner = Planner()
    built = []
    occupancy = planner_module.occupancy
    monkeypatch.setattr(
        planner_module, "occupancy", lambda *a, **kw: built.append(1) or occupancy(*a, **kw)
    )
    first = [planner.log_probs(env) for env in envs]
    again = [planner.log_probs(env) for env in envs]
    assert len(built) == 4
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a, b)
    for env in envs:
        env.close()
