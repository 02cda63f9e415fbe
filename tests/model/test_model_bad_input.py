"""The bad-input corpus: every malformed tree file gives exit 2 and one clear line."""

import json
import re

import pytest
from support import run_cli, small_tree

from xain_verify._io import canonical_json, sha256_hex


def _valid_doc(schema):
    tree = small_tree(schema)
    # Five nodes so that cycles and shared children can be expressed.
    tree = type(tree)(
        schema=schema,
        left=[1, -1, 3, -1, -1],
        right=[2, -1, 4, -1, -1],
        feature=[0, -1, 1, -1, -1],
        threshold=[1.5, 0.0, 0.25, 0.0, 0.0],
        action=[-1, 3, -1, 2, 0],
    )
    return tree.to_dict()


def _rehash(doc):
    doc = {k: v for k, v in doc.items() if k != "content_hash"}
    doc["content_hash"] = sha256_hex(canonical_json(doc))
    return doc


def _mutate(schema, fn):
    doc = _valid_doc(schema)
    fn(doc)
    return json.dumps(_rehash(doc))


def _set(path, value):
    def fn(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return fn


CORPUS = {
    "truncated": (lambda s: json.dumps(_valid_doc(s))[:150], r"not valid JSON .*truncated"),
    "not_an_object": (lambda s: "[1, 2, 3]", "expected a JSON object"),
    "unknown_format_version": (
        lambda s: _mutate(s, _set(["format_version"], 7)),
        r"format_version: unknown format version 7",
    ),
    "cycle": (
        lambda s: _mutate(s, _set(["nodes", "left", 2], 0)),
        r"nodes\.left\[2\]: child 0 does not come after its parent \(a cycle or back edge\)",
    ),
    "child_out_of_range": (
        lambda s: _mutate(s, _set(["nodes", "right", 2], 99)),
        r"nodes\.right\[2\]: child 99 is out of range 0\.\.4",
    ),
    "shared_child": (
        lambda s: _mutate(s, _set(["nodes", "right", 2], 3)),
        r"nodes\[3\]: node has more than one parent",
    ),
    "one_child_only": (
        lambda s: _mutate(s, _set(["nodes", "right", 2], -1)),
        r"nodes\[2\]: an internal node needs both children",
    ),
    "nan_threshold": (
        lambda s: json.dumps(_valid_doc(s)).replace('"threshold": [1.5', '"threshold": [NaN'),
        r"NaN is not allowed in JSON",
    ),
    "infinite_threshold": (
        # Tree validation runs before the hash check, so the hash can stay stale.
        lambda s: json.dumps(_valid_doc(s)).replace("0.25", "1e999"),
        r"number 1e999 is out of range",
    ),
    "unknown_action": (
        lambda s: _mutate(s, _set(["nodes", "action", 3], 12)),
        r"nodes\.action\[3\]: action 12 is not in schema 'crowdnav' \(0\.\.9\)",
    ),
    "feature_count_mismatch": (
        lambda s: _mutate(s, _set(["feature_names"], s.feature_names[:200])),
        r"feature_names: 200 features, but schema 'crowdnav' has 213",
    ),
    "feature_out_of_range": (
        lambda s: _mutate(s, _set(["nodes", "feature", 2], 213)),
        r"nodes\.feature\[2\]: feature 213 is out of range 0\.\.212",
    ),
    "unknown_schema": (
        lambda s: _mutate(s, _set(["schema", "name"], "warehouse9")),
        r"unknown schema 'warehouse9'",
    ),
    "edited_after_writing": (
        lambda s: json.dumps(_valid_doc(s)).replace('"threshold": [1.5', '"threshold": [1.25'),
        r"content_hash: content hash .* does not match",
    ),
    "string_in_node_array": (
        lambda s: _mutate(s, _set(["nodes", "feature", 0], "goal_dist")),
        r'nodes\.feature\[0\]: expected an integer, got "goal_dist"',
    ),
}


@pytest.mark.parametrize("case", sorted(CORPUS))
@pytest.mark.parametrize("command", ["show", "export"])
def test_bad_tree_exits_2_with_one_line(tmp_path, crowdnav, case, command):
    make, message = CORPUS[case]
    path = tmp_path / f"{case}.json"
    path.write_text(make(crowdnav))
    before = path.read_bytes()
    code, out, err = run_cli(command, path)
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert str(path) in lines[0]
    assert re.search(message, lines[0]), lines[0]
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def test_million_node_tree_is_refused_quickly(tmp_path):
    n = 1_000_000
    # A valid-looking chain in the right shape; refused on size alone.
    doc = {
        "format": "xain-tree",
        "format_version": 1,
        "nodes": {k: [-1] * n for k in ("left", "right", "feature", "action")},
    }
    doc["nodes"]["threshold"] = [0.0] * n
    from xain_verify import load_schema

    schema = load_schema("crowdnav")
    doc["schema"] = {"name": "crowdnav", "hash": schema.hash}
    doc["feature_names"] = schema.feature_names
    doc["action_names"] = schema.action_names
    doc["provenance"] = {}
    doc["content_hash"] = "sha256:0"
    path = tmp_path / "huge.json"
    path.write_text(json.dumps(doc))
    code, out, err = run_cli("show", path)
    assert code == 2 and out == ""
    assert "1000000 nodes is more than the limit of 500000" in err
    assert len(err.strip().splitlines()) == 1


def test_oversized_file_is_refused_before_reading(tmp_path, monkeypatch):
    from xain_verify.model import _tree

    path = tmp_path / "big.json"
    path.write_bytes(b" " * 2048)
    monkeypatch.setattr(_tree, "MAX_TREE_BYTES", 1024)
    from xain_verify import InputError, TreePolicy

    with pytest.raises(InputError, match=r"big\.json: the tree file is .* over the"):
        TreePolicy.load(path)
