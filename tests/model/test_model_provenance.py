"""A tree's provenance is read-only, so its content hash is computed once and stays true."""

from __future__ import annotations

import copy
import json
import pickle

import pytest

from xain_verify import TreePolicy
from xain_verify._io import canonical_json, sha256_hex
from xain_verify.model._frozen import thaw

MVIPER = "trees/crowdnav/mviper.json"


def _fresh_hash(tree) -> str:
    doc = tree.to_dict()
    del doc["content_hash"]
    return sha256_hex(canonical_json(doc))


def _tree():
    return TreePolicy(schema="crowdnav", left=[1, -1, -1], right=[2, -1, -1], feature=[0, -1, -1],
                      threshold=[1.5, 0, 0], action=[-1, 3, 2],
                      provenance={"method": "hand", "changes": [{"leaf": 1}], "n": {"a": [1, 2]}})  # fmt: skip


@pytest.mark.parametrize(
    "mutate",
    [
        lambda p: p.__setitem__("x", 1),
        lambda p: p.update(x=1),
        lambda p: p.pop("method"),
        lambda p: p.setdefault("x", 1),
        lambda p: p.__delitem__("method"),
        lambda p: p["changes"].append({"leaf": 2}),
        lambda p: p["changes"][0].__setitem__("leaf", 9),
        lambda p: p["n"]["a"].extend([3]),
        lambda p: p["n"]["a"].sort(),
    ],
)
def test_provenance_mutation_is_refused(mutate):
    tree = _tree()
    before = tree.content_hash
    with pytest.raises(TypeError, match=r"replace\(provenance="):
        mutate(tree.provenance)
    assert tree.content_hash == before == _fresh_hash(tree)


def test_provenance_reads_as_plain_json_and_copies_are_mutable():
    tree = _tree()
    p = tree.provenance
    assert isinstance(p, dict) and isinstance(p["changes"], list)
    assert json.loads(json.dumps(p)) == {
        "method": "hand",
        "changes": [{"leaf": 1}],
        "n": {"a": [1, 2]},
    }
    plain = thaw(p)
    plain["changes"].append({"leaf": 2})  # a plain deep copy: no error
    shallow = copy.copy(p)
    shallow["x"] = 1
    assert "x" not in p and len(p["changes"]) == 1
    deep = copy.deepcopy(tree)  # a deep-copied tree stays immutable and hashes the same
    with pytest.raises(TypeError):
        deep.provenance["changes"].append({"leaf": 2})
    assert deep.content_hash == tree.content_hash == _fresh_hash(deep)


def test_replace_makes_a_new_hash_and_pickle_keeps_it():
    tree = _tree()
    other = tree.replace(provenance={**tree.provenance, "note": "x"})
    assert other.content_hash != tree.content_hash
    assert other.content_hash == _fresh_hash(other)
    back = pickle.loads(pickle.dumps(other))
    assert back.content_hash == other.content_hash
    with pytest.raises(TypeError):
        back.provenance["y"] = 1


def test_rebound_attribute_is_hashed_afresh():
    tree = _tree()
    h = tree.content_hash
    tree.provenance = {"method": "other"}  # never done by the package: still not stale
    assert tree.content_hash != h
    assert tree.content_hash == _fresh_hash(tree)


def test_shipped_tree_hash_and_bytes_unchanged(tmp_path):
    tree = TreePolicy.load(MVIPER)  # load re-checks the stored hash
    assert tree.content_hash == json.loads(open(MVIPER).read())["content_hash"]
    tree.save(tmp_path / "t.json")
    assert (tmp_path / "t.json").read_text() == open(MVIPER).read()
