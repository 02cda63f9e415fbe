import builtins
import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from support import REPO, run_cli, small_tree

from xain_verify import InputError, TreePolicy, load_schema
from xain_verify.model import available_schemas, registered_schema


def test_crowdnav_layout_matches_the_paper(crowdnav):
    assert crowdnav.n_features == 213
    names = crowdnav.feature_names
    assert names[:3] == ["goal_dist", "goal_bearing", "prev_action"]
    grid = crowdnav.grid
    assert (grid.rows, grid.cols, grid.frames) == (7, 10, ("t", "t-1", "t-2"))
    assert grid.row_edges_m == (0.1, 0.3, 0.5, 0.7, 1.0, 2.0, 3.0, 4.0)
    assert grid.col_edges_deg[0] == -120 and grid.col_edges_deg[-1] == 120
    # index = offset + frame*70 + row*10 + col
    assert grid.index(0, 0, 0) == 3 and names[3] == "occ[t][r0][c0]"
    assert grid.index(0, 6, 9) == 72
    assert grid.index(1, 0, 0) == 73 and names[73] == "occ[t-1][r0][c0]"
    assert grid.index(2, 6, 9) == 212 and names[212] == "occ[t-2][r6][c9]"
    assert names[grid.index(1, 2, 7)] == "occ[t-1][r2][c7]"
    assert grid.indices(2)[3, 4] == grid.index(2, 3, 4)
    assert all(crowdnav.features[i].kind == "binary" for i in range(3, 213))
    assert crowdnav.features[0].low == 0 and crowdnav.features[0].high == 20
    assert crowdnav.features[1].high == pytest.approx(math.pi)
    assert crowdnav.features[2].kind == "int" and crowdnav.features[2].high == 9


def test_crowdnav_actions_in_paper_order(crowdnav):
    expected = [
        ("forward-left", 1, 1),
        ("rotate-left", 0, 1),
        ("forward", 1, 0),
        ("stop", 0, 0),
        ("forward-right", 1, -1),
        ("rotate-right", 0, -1),
        ("slow-forward-left", 0.5, 0.5),
        ("slow-rotate-left", 0, 0.5),
        ("slow-forward-right", 0.5, -0.5),
        ("slow-rotate-right", 0, -0.5),
    ]
    assert [(a.name, a.v, a.w) for a in crowdnav.actions] == expected
    assert crowdnav.actions_with_tag("stop") == [3]
    assert crowdnav.actions_with_tag("forward") == [0, 2, 4, 6, 8]
    assert crowdnav.actions_with_tag("rotate-left") == [1, 7]
    assert crowdnav.actions_with_tag("rotate-right") == [5, 9]
    assert crowdnav.actions_with_tag("slow") == [6, 7, 8, 9]


def test_load_by_name_and_by_path_agree(crowdnav):
    assert "crowdnav" in available_schemas()
    same = load_schema(crowdnav.source)
    assert same.hash == crowdnav.hash
    assert crowdnav.hash.startswith("sha256:") and len(crowdnav.hash) == 71


def test_observation_bounds_are_the_float32_casts(crowdnav):
    low, high = crowdnav.observation_bounds()
    assert low.dtype == high.dtype == np.float32
    assert np.array_equal(low, crowdnav.low.astype(np.float32))
    assert np.array_equal(high, crowdnav.high.astype(np.float32))
    assert low[1] == np.float32(-np.pi) and float(low[1]) < -math.pi  # outward at pi
    low[0] = 7  # fresh arrays: the schema is unchanged
    assert crowdnav.observation_bounds()[0][0] == 0


def test_sampled_states_lie_in_the_domain(crowdnav):
    X = crowdnav.sample(500, random_state=1)
    assert X.dtype.name == "float32"
    low, high = crowdnav.observation_bounds()
    assert (X >= low).all() and (X <= high).all()
    assert set(X[:, 3:].ravel().tolist()) <= {0.0, 1.0}


def test_unknown_schema_name():
    with pytest.raises(InputError, match=r"unknown schema 'nope'.*crowdnav"):
        load_schema("nope")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = 'x'\nfeatures = []\nactions = [", r"bad\.toml: not valid TOML"),
        ("name = 'x'\nactions = []\n", r"bad\.toml: missing key 'features'"),
        (
            "name = 'x'\n[[features]]\nname = 'a'\nkind = 'complex'\n[[actions]]\nname='s'\nv=0\nw=0\ntags=['stop']\n",
            r"bad\.toml:features\[0\]\.kind: unknown kind 'complex'",
        ),
        (
            "name = 'x'\n[[features]]\nname = 'a'\nkind = 'real'\n[[actions]]\nname='go'\nv=1\nw=0\ntags=['stop']\n",
            r"actions\[0\]\.tags: tag 'stop' does not fit",
        ),
        (
            "name = 'x'\n[[features]]\nname = 'a'\nkind = 'real'\nhihg = 2\n",
            r"features\[0\]\.hihg: unknown key; use one of description, high, kind, low, name, unit",
        ),
        (
            "name = 'x'\n[[features]]\nname = 'a'\nkind = 'real'\nhigh = 1e39\n",
            r"features\[0\]: the bounds must lie within \+-3\.40282e\+38",
        ),
        (
            "name = 'x'\n[[features]]\nname = 'a'\nkind = 'int'\nlow = -20000000\n",
            r"features\[0\]: the bounds must lie within \+-1\.67772e\+07",
        ),
        (
            "name = 'x'\n[[features]]\nname = 'a'\nkind = 'real'\n[[actions]]\nname='go'\nv=1\nw=0\n",
            r"actions\[0\]\.tags: v=1\.0, w=0\.0 calls for the tag 'forward'",
        ),
    ],
)
def test_malformed_schema_names_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        load_schema(path)


# ----------------------------------------------------------------------------- names stay names

EVIL_NAMES = [
    "../../../../etc/passwd",
    "/etc/passwd",
    "crowdnav.toml",
    "schemas/crowdnav",
    "..",
    "CrowdNav",
    "crowdnav\n",
    "ｃrowdnav",  # fullwidth c
    "c" * 65,
    "",
]


def tree_doc(name, schema):
    tree = small_tree(schema)
    doc = tree.to_dict()
    doc["schema"]["name"] = name
    return doc


class Opened:
    """Records every path opened, read or stat-ed through the usual functions."""

    def __init__(self, monkeypatch):
        self.paths = []
        for owner, attr in [
            (builtins, "open"),
            (io, "open"),
            (os, "open"),
            (os, "stat"),
            (Path, "open"),
            (Path, "read_bytes"),
            (Path, "read_text"),
            (Path, "stat"),
        ]:
            monkeypatch.setattr(owner, attr, self.wrap(getattr(owner, attr)))

    def wrap(self, real):
        def spy(first, *args, **kwargs):
            if not isinstance(first, int):  # a descriptor: its path was recorded when opened
                self.paths.append(str(first))
            return real(first, *args, **kwargs)

        return spy


@pytest.mark.parametrize("name", EVIL_NAMES)
def test_a_schema_name_in_a_tree_is_a_name_never_a_path(tmp_path, monkeypatch, crowdnav, name):
    # A copy of the real schema at the path named: hash and content would match.
    target = tmp_path / "copy.toml"
    target.write_text(Path(crowdnav.source).read_text())
    tree_path = tmp_path / "tree.json"
    doc = tree_doc(str(target) if name == "/etc/passwd" else name, crowdnav)
    tree_path.write_text(json.dumps(doc))
    opened = Opened(monkeypatch)
    with pytest.raises(InputError) as info:
        TreePolicy.load(tree_path)
    monkeypatch.undo()
    err = str(info.value)
    assert err.startswith(f"{tree_path}:schema.name: ")
    assert "-s/--schema FILE" in err
    assert str(tree_path) in opened.paths  # the spy sees reads
    assert all(p == str(tree_path) for p in opened.paths), opened.paths


def test_a_path_as_schema_name_exits_2_without_reading_it(tmp_path, crowdnav):
    sentinel = tmp_path / "sentinel.toml"
    sentinel.write_text(Path(crowdnav.source).read_text())
    os.chmod(sentinel, 0)  # opening it would fail with "permission denied" (unless root)
    for name in ("../../../../etc/passwd", str(sentinel)):
        path = tmp_path / "t.json"
        path.write_text(json.dumps(tree_doc(name, crowdnav)))
        code, out, err = run_cli("check", path)
        assert code == 2 and out == ""
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert "is not a schema name" in err and "schema.name" in err
        assert "passwd:" not in err and "TOML" not in err


def test_a_custom_schema_comes_from_the_command_line(tmp_path):
    tiny_schema = REPO / "tests/data/verify_tiny.toml"
    tiny = TreePolicy(
        schema=tiny_schema, left=[-1], right=[-1], feature=[-1], threshold=[0], action=[1]
    )
    path = tmp_path / "tiny.json"
    tiny.save(path)
    # The file names 'verify-tiny', which is not shipped: refused, pointing at -s.
    with pytest.raises(
        InputError, match=r"schema\.name: unknown schema 'verify-tiny'.*-s/--schema"
    ):
        TreePolicy.load(path)
    assert TreePolicy.load(path, schema=tiny_schema).schema.name == "verify-tiny"
    for command in ("show", "export"):
        code, out, err = run_cli(command, path, "-s", tiny_schema)
        assert (code == 0 and "verify-tiny" in out + err) or "stop" in out, (out, err)
        code, out, err = run_cli(command, path)
        assert code == 2 and "unknown schema 'verify-tiny'" in err


def test_registered_schema(crowdnav):
    assert registered_schema("crowdnav") is crowdnav
    for name in [*EVIL_NAMES, None, 3, ["crowdnav"]]:
        with pytest.raises(InputError, match="schema"):
            registered_schema(name)


def test_a_schema_file_needs_a_valid_name(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        "name = '../x'\nfeatures = []\n[[actions]]\nname='s'\nv=0\nw=0\ntags=['stop']\n"
    )
    with pytest.raises(InputError, match=r"s\.toml:name: '\.\./x' is not a valid schema name"):
        load_schema(path)


@pytest.mark.parametrize("name", ["../../../../etc/passwd", "crowdnav.toml", "nope"])
def test_a_training_config_names_a_registered_schema(tmp_path, name):
    from xain_verify.train import load_config

    path = tmp_path / "c.toml"
    path.write_text(f'total_timesteps = 10\n[env]\nid = "CartPole-v1"\nschema = "{name}"\n')
    with pytest.raises(InputError, match=r"c\.toml:4:1: env\.schema: .*schema"):
        load_config(path)
