"""The shipped trees under simtest: quick property runs in the default suite, long ones slow.

What the runs show (and these tests keep true):

- ``trees/crowdnav/mviper.json`` does not collide in random arenas, but in the
  held-out dead end (``utrap``) it never reaches the goal: the failure shrinks
  to the U's three walls with nothing else.
- ``trees/examples/handbuilt.json`` and its repair ``handbuilt_repaired.json``
  collide with the U's back wall. The repair removes the freezing leaf (a
  spec violation), it does not teach a 10-leaf tree to avoid walls, so the
  repaired tree does not pass these runs either.
"""

import pytest
from support import REPO

from xain_verify.simtest import search
from xain_verify.simtest._properties import failures, resolve_properties, run_world
from xain_verify.simtest.strategies import scenario_worlds, worlds
from xain_verify.train import load_policy, policy_data

MVIPER = REPO / "trees/crowdnav/mviper.json"
HANDBUILT = REPO / "trees/examples/handbuilt.json"
REPAIRED = REPO / "trees/examples/handbuilt_repaired.json"


def _reproduces(policy, result):
    """The shrunk world fails the same property when run again (as eval would run it)."""
    trajectory, _ = run_world(policy, result.world)
    return result.property in failures(trajectory, resolve_properties([result.property]))


@pytest.mark.parametrize(
    "tree, prop",
    [(MVIPER, "reaches-goal"), (HANDBUILT, "no-collision"), (REPAIRED, "no-collision")],
)
def test_quick_utrap_failure_shrinks_to_the_three_walls(tree, prop):
    policy = load_policy(tree)
    r = search(policy, scenario_worlds("utrap", max_steps=150), properties=[prop], examples=3)
    assert r.property == prop
    assert r.world.n_obstacles == 3 and r.world.n_pedestrians == 0
    assert _reproduces(policy, r)


def test_quick_mviper_does_not_collide_in_random_arenas():
    policy = load_policy(MVIPER)
    r = search(
        policy, worlds(obstacles=(0, 4), max_steps=150), properties=["no-collision"], examples=6
    )
    assert r.property is None and r.failing == {"no-collision": 0}


@pytest.mark.slow
@pytest.mark.parametrize("tree", [MVIPER, HANDBUILT, REPAIRED])
@pytest.mark.parametrize("where", ["utrap", "random"])
def test_long_property_runs(tree, where, tmp_path):
    policy = load_policy(tree)
    strategy = scenario_worlds("utrap") if where == "utrap" else worlds(max_steps=300)
    runs = [
        search(
            policy if j == 1 else policy_data(policy),  # workers get the policy as data
            strategy,
            examples=40,
            seed=7,
            jobs=j,
            database=tmp_path / str(j),
        )
        for j in (1, 2)
    ]
    assert runs[0].failing == runs[1].failing and runs[0].world == runs[1].world
    r = runs[0]
    if tree == MVIPER and where == "utrap":
        assert r.failing["reaches-goal"] == r.examples
    if tree != MVIPER and where == "utrap":
        assert r.failing["no-collision"] == r.examples
    if r.world is not None:
        assert _reproduces(policy, r)
        assert r.world.n_obstacles <= r.first_world.n_obstacles
