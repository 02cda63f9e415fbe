"""The simtest harness: world strategies, properties, and the search with shrinking."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, find, given, settings
from hypothesis.errors import InvalidArgument as HypothesisInvalidArgument

from xain_verify.exceptions import InputError
from xain_verify.sim import load_scenario
from xain_verify.sim.metrics import Trajectory
from xain_verify.simtest import PROPERTIES, check_world, search
from xain_verify.simtest._properties import failures, resolve_properties, run_world
from xain_verify.simtest._world import has_free_path
from xain_verify.simtest.strategies import InvalidArgument, scenario_worlds, worlds

# No explain phase: it re-runs the strategy hundreds of times to annotate a failure.
SHRINK = settings(database=None, phases=[Phase.generate, Phase.shrink])
FAST = settings(
    max_examples=15, database=None, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


@FAST
@given(worlds(obstacles=(0, 8), pedestrians=(0, 2)))
def test_drawn_worlds_parse_and_have_a_free_path(world):
    scenario = world.to_scenario()  # the parser accepts it: start and goal free, speeds legal
    s, g = world.data["start"], world.data["goal"]
    assert has_free_path(scenario, (s["x"], s["y"]), (g["x"], g["y"]))
    assert 2.0 <= math.hypot(g["x"] - s["x"], g["y"] - s["y"]) <= 6.0
    assert not scenario.random_obstacles and not scenario.random_pedestrians
    assert all(p["speed"] <= 0.8 for p in world.data["pedestrians"])


@FAST
@given(scenario_worlds("utrap"))
def test_scenario_worlds_keep_the_fixed_walls_and_the_ranges(world):
    scenario = world.to_scenario()
    walls = load_scenario("sim/scenarios/heldout/utrap.toml").boxes
    assert scenario.boxes[: len(walls)] == walls
    s, g = world.data["start"], world.data["goal"]
    assert -4.5 <= s["x"] <= 0.5 and -1.2 <= s["y"] <= 1.2 and -40 <= s["heading"] <= 40
    assert 3.5 <= g["x"] <= 5.2
    assert world.n_obstacles <= 3 + 5 and world.n_pedestrians <= 2


def test_worlds_shrink_to_the_fewest_obstacles():
    # Shrinking reaches exactly the smallest world the condition allows.
    w = find(worlds(), lambda w: w.n_obstacles >= 2, settings=SHRINK)
    assert w.n_obstacles == 2 and w.n_pedestrians == 0
    u = find(
        scenario_worlds("utrap"), lambda w: w.n_obstacles >= 4, settings=settings(database=None)
    )
    assert u.n_obstacles == 4 and u.n_pedestrians == 0  # the U's three walls and one more


def test_world_toml_round_trips_through_a_file(tmp_path):
    w = find(worlds(), lambda w: w.n_obstacles >= 3 and w.n_pedestrians >= 1, settings=SHRINK)
    path = tmp_path / "w.toml"
    path.write_text(w.to_toml())
    a, b = w.to_scenario(), load_scenario(path)
    np.testing.assert_array_equal(a._arrays[0], b._arrays[0])
    np.testing.assert_array_equal(a._arrays[1], b._arrays[1])
    assert a.start == b.start and a.goal == b.goal and a.pedestrians == b.pedestrians
    la, lb = a.sample(np.random.default_rng(1)), b.sample(np.random.default_rng(2))
    np.testing.assert_array_equal(la.start, lb.start)  # nothing random is left


@pytest.mark.parametrize(
    "kwargs",
    [
        {"size": (1.0, 8.0)},
        {"size": 8.0},
        {"obstacles": (3, 1)},
        {"obstacles": (0, 2.5)},
        {"speed": (0.1, 1.5)},
        {"goal_distance": (0.1, 2.0)},
        {"max_steps": 0},
        {"pedestrians": (0, math.nan)},
    ],
)
def test_bad_strategy_arguments_raise_the_named_error(kwargs):
    with pytest.raises(InvalidArgument) as info:
        worlds(**kwargs)
    assert isinstance(info.value, HypothesisInvalidArgument)
    assert isinstance(info.value, InputError)


def test_scenario_worlds_refuses_an_unknown_scenario():
    with pytest.raises(InvalidArgument, match="unknown scenario"):
        scenario_worlds("nowhere")


def _traj(actions, poses, event):
    return Trajectory(
        actions=actions, rewards=np.zeros(len(actions)), event=event, poses=poses, goal=[5.0, 0.0]
    )


def test_properties_on_hand_made_episodes():
    props = resolve_properties(None)
    assert [p.name for p in props] == list(PROPERTIES)
    still = _traj([3] * 30, np.zeros((31, 3)), "timeout")
    assert set(failures(still, props)) == {"no-freeze", "reaches-goal"}
    assert failures(still, props)["no-freeze"] == "freezes from step 0 for 30 steps (3.0 s)"
    wiggle = [0, 0, 2, 4, 4] * 3  # left-left-?-right-right: the window-5 pattern
    xs = np.linspace(0, 5, len(wiggle) + 1)
    moving = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
    assert set(failures(_traj(wiggle, moving, "goal"), props)) == {"no-oscillation"}
    crash = _traj([2] * 15, moving, "collision")
    assert failures(crash, props)["no-collision"] == "collides at step 15"
    with pytest.raises(InputError, match="unknown property"):
        resolve_properties(["no-such"])


def test_check_world_raises_on_a_broken_property():
    from xain_verify.sim import CrowdNavEnv
    from xain_verify.simtest import PropertyFailure
    from xain_verify.train import load_policy

    baseline = load_policy("baseline", env=CrowdNavEnv)

    world = find(scenario_worlds("utrap", max_steps=30), lambda w: True, settings=SHRINK)
    with pytest.raises(PropertyFailure, match="reaches-goal"):
        check_world(baseline, world, properties=["reaches-goal"])
    traj, layout = run_world(baseline, world)
    assert traj.length == 30 and layout.boxes.shape[0] == 3 + 4


@pytest.fixture(scope="module")
def mviper():
    from xain_verify.train import load_policy

    return load_policy("trees/crowdnav/mviper.json")


def test_search_does_not_depend_on_jobs(mviper, tmp_path):
    from xain_verify.train import policy_data

    strategy = scenario_worlds("utrap", max_steps=80)
    runs = [  # in this process from the object, in two workers from the tree's data
        search(policy, strategy, properties=["no-oscillation"], examples=8, seed=3, jobs=j)
        for policy, j in ((mviper, 1), (policy_data(mviper), 2))
    ]
    assert runs[0].failing == runs[1].failing
    assert runs[0].world == runs[1].world and runs[0].reason == runs[1].reason
    assert runs[0].property == "no-oscillation"  # a failure was found and shrunk, the same way


def test_search_shrinks_and_a_rerun_tries_the_last_failure_first(mviper, tmp_path):
    strategy = worlds(obstacles=(1, 6), pedestrians=(0, 1), max_steps=120)
    first = search(
        mviper, strategy, properties=["reaches-goal"], examples=6, seed=1, database=tmp_path
    )
    assert first.property == "reaches-goal" and first.world is not None
    assert first.world.n_obstacles <= first.first_world.n_obstacles
    traj, _ = run_world(mviper, first.world)
    assert traj.event != "goal"  # the shrunk world still fails
    # Another seed: the database replays the saved failure before drawing anything new.
    again = search(
        mviper, strategy, properties=["reaches-goal"], examples=3, seed=99, database=tmp_path
    )
    assert again.first_world == first.world
    assert again.world == first.world  # already minimal
