"""sim's executor data: worlds and policies rebuilt on a worker are the driver's."""

import pytest
from support import REPO

from xain_verify import TreePolicy
from xain_verify.exceptions import InputError
from xain_verify.execute import Load
from xain_verify.execute._registry import lookup_loader
from xain_verify.sim import load_world
from xain_verify.sim.tasks import policy_data, world_data


@pytest.mark.parametrize("name", ["stage5", "heldout/utrap", "gen/pillars/17", "warehouse-follow"])
def test_a_world_sent_as_data_is_the_same_world(name):
    _, world = load_world(name)
    data = world_data(world)
    assert ("bytes" in data.data) == (not name.startswith(("gen/", "warehouse")))
    again = lookup_loader("sim.world").fn(data.data)
    assert again == world and again.name == world.name


def test_a_tree_sent_as_data_is_the_same_tree_and_a_bad_one_names_its_file():
    tree = TreePolicy.load(REPO / "trees/crowdnav/xain.json")
    data = policy_data(tree)
    assert isinstance(data, Load) and data.local is tree
    again = lookup_loader("sim.policy").fn(data.data)
    assert again.content_hash == tree.content_hash
    bad = {"kind": "tree", "tree": {"file": "mine.json", "bytes": b'{"format": 1}'}}
    with pytest.raises(InputError, match=r"^mine\.json"):
        lookup_loader("sim.policy").fn(bad)
    with pytest.raises(TypeError, match="cannot be sent"):
        policy_data(object())
