"""Tree editing: new trees, stable node ids, exact float32 splits, provenance."""

import numpy as np
import pytest
from support import small_tree

from xain_verify import TreePolicy
from xain_verify.model import Change, Split, edit


def test_set_leaf_actions_returns_a_new_tree_and_records_the_change(crowdnav):
    tree = small_tree(crowdnav)
    before = tree.to_dict()
    new = tree.with_leaf_actions({1: "rotate-left"})
    assert tree.to_dict() == before  # never mutated
    assert new.action.tolist() == [-1, 1, 2]
    prov = new.provenance
    assert prov["parent"]["content_hash"] == tree.content_hash
    assert prov["changes"] == [{"leaf": 1, "old_action": "stop", "new": "rotate-left"}]
    # The new tree is a valid artifact that round-trips.
    assert TreePolicy(schema=crowdnav, **{k: v for k, v in new.to_dict()["nodes"].items()})


def test_split_leaf_keeps_ids_appends_children_and_routes_exactly(crowdnav, tmp_path):
    tree = small_tree(crowdnav)
    t = float(np.float32(0.3))
    new = tree.split_leaf(2, "goal_bearing", t, left="forward-right", right="forward-left")
    assert new.node_count == 5
    assert (new.left[:3] == [1, -1, 3]).all() and (new.right[:3] == [2, -1, 4]).all()
    assert all(new.left[p] > p for p in np.flatnonzero(~new.is_leaf))
    X = np.zeros((3, crowdnav.n_features), dtype=np.float32)
    X[:, 0] = 5.0
    x = np.float32(t)
    X[:, 1] = [x, np.nextafter(x, np.float32(1)), -1.0]
    assert new.predict(X).tolist() == [4, 0, 4]
    assert new.predict(X[:, :].copy() * 0).tolist() == [3, 3, 3]  # leaf 1 untouched
    change = new.provenance["changes"][0]
    assert change["leaf"] == 2 and change["old_action"] == "forward"
    assert change["new"] == {
        "feature": "goal_bearing",
        "threshold": t,
        "left": "forward-right",
        "right": "forward-left",
    }
    new.save(tmp_path / "t.json")
    assert TreePolicy.load(tmp_path / "t.json").content_hash == new.content_hash


def test_nested_subtrees_and_change_info(crowdnav):
    tree = small_tree(crowdnav)
    sub = Split(3, 0.5, 2, Split(4, 0.5, 1, 5))
    new = edit(tree, [Change(2, sub, {"spec": "collision", "rule": 1})], method="repair")
    assert new.node_count == 3 + 4 and new.provenance["method"] == "repair"
    assert new.provenance["changes"][0]["spec"] == "collision"
    X = np.zeros((3, crowdnav.n_features), dtype=np.float32)
    X[:, 0] = 5.0
    X[1, 3] = 1
    X[2, 3:5] = 1
    assert new.predict(X).tolist() == [2, 1, 5]


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ([Change(0, 1)], "not a leaf"),
        ([Change(9, 1)], "not a leaf"),
        ([Change(1, 1), Change(1, 2)], "two changes"),
        ([Change(1, 99)], "not an action index"),
        ([Change(1, Split(1, 0.1, 1, 2))], "not a finite float32"),
        ([Change(1, Split(999, 0.5, 1, 2))], "out of range"),
    ],
)
def test_bad_edits_are_refused(crowdnav, changes, match):
    with pytest.raises(ValueError, match=match):
        edit(small_tree(crowdnav), changes)
