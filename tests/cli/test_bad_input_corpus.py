"""The bad-input corpus: every file kind and every numeric option.

Each case is a command line over a crafted input (tree, spec, scenario, schema,
training config, expert zip) or a bad option value. Every one must exit 2 with
exactly one line on stderr, no traceback, and leave every file in its folder
byte-identical (no output written, nothing overwritten). The commands run in
process through :func:`xain_verify.cli.main`; a few run as real subprocesses
(``test_corpus_through_the_console_entry_point``).

Cases in another helper's area that are not fixed yet get the mark
``_owned(helper, branch)``, an ``xfail(strict=True)``: it flips to a failure (and
must be removed) when the fix lands. Every such case has landed: none is marked.
Cases that would allocate tens of GiB or run for hours if they regressed run in a
guarded subprocess (``GUARDED``).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import zipfile
from pathlib import Path

import pytest
from support import REPO, run_cli

from xain_verify._io import canonical_json, sha256_hex
from xain_verify.cli import main

TREE = REPO / "trees" / "examples" / "handbuilt.json"
EXPERT = REPO / "trees" / "crowdnav" / "expert.zip"
SCHEMA = REPO / "xain_verify" / "model" / "schemas" / "crowdnav.toml"
SPEC = REPO / "specs" / "goal-ahead-idle.toml"
SCENARIO = REPO / "sim" / "scenarios" / "stage4.toml"
CONFIG = 'name = "c"\ntotal_timesteps = 1000\n[env]\nid = "CartPole-v1"\nn_envs = 2\n[ppo]\nn_steps = 32\nbatch_size = 64\n'


def _owned(helper: str, branch: str):
    return pytest.mark.xfail(strict=True, reason=f"owned by {helper}, lands with branch {branch}")


# ----------------------------------------------------------------------------- builders
def _tree_doc() -> dict:
    return json.loads(TREE.read_text())


def _write_tree(tmp: Path, doc: dict, *, rehash: bool = True, name: str = "t.json") -> Path:
    """Write ``doc``; with ``rehash``, as an attacker would: a content hash that matches."""
    if rehash:
        doc = {k: v for k, v in doc.items() if k != "content_hash"}
        doc["content_hash"] = sha256_hex(canonical_json(doc))
    path = tmp / name
    path.write_text(json.dumps(doc))
    return path


def _tree(mutate, **kw):
    def make(tmp):
        doc = _tree_doc()
        mutate(doc)
        return _write_tree(tmp, doc, **kw)

    return make


def _leaf(doc) -> int:
    return doc["nodes"]["left"].index(-1)


def _internal(doc) -> int:
    return next(i for i, v in enumerate(doc["nodes"]["left"]) if v != -1)


def _raw_tree(text: str):
    def make(tmp):
        path = tmp / "t.json"
        path.write_text(text)
        return path

    return make


def _chain_tree(n_internal: int):
    """A valid CART chain (node 2k tests goal_dist, 2k+1 is a leaf): 2n+1 nodes, n deep."""

    def make(tmp):
        doc = _tree_doc()
        n = 2 * n_internal + 1
        left, right = [-1] * n, [-1] * n
        for k in range(n_internal):
            left[2 * k], right[2 * k] = 2 * k + 1, 2 * k + 2
        doc["nodes"] = {
            "left": left,
            "right": right,
            "feature": [0 if v != -1 else -1 for v in left],
            "threshold": [1.0 if v != -1 else 0.0 for v in left],
            "action": [-1 if v != -1 else 3 for v in left],
        }
        return _write_tree(tmp, doc)

    return make


def _text(src: Path, old: str | None, new: str, name: str):
    def make(tmp):
        text = src.read_text()
        if old is None:
            text += "\n" + new + "\n"
        else:
            assert old in text, old
            text = text.replace(old, new, 1)
        path = tmp / name
        path.write_text(text)
        return path

    return make


def _expert(mutate_meta=None, members=None):
    def make(tmp):
        dst = tmp / "e.zip"
        with zipfile.ZipFile(EXPERT) as zin, zipfile.ZipFile(dst, "w") as zout:
            for name in zin.namelist():
                data = zin.read(name)
                if name == "expert.json" and mutate_meta is not None:
                    meta = json.loads(data)
                    mutate_meta(meta)
                    data = json.dumps(meta).encode()
                zout.writestr(name, data)
            for name, data in (members or {}).items():
                zout.writestr(name, data)
        return dst

    return make


def _expert_member_size(size: int):
    """A zip whose policy.pt declares ``size`` bytes decompressed (a zip bomb's header)."""

    def make(tmp):
        dst = _expert()(tmp)
        data = bytearray(dst.read_bytes())
        info = zipfile.ZipFile(dst).getinfo("policy.pt")
        # Central directory entry: signature PK\1\2, uncompressed size at offset 24.
        sig = b"PK\x01\x02"
        pos = data.find(sig)
        while pos != -1:
            name_len = int.from_bytes(data[pos + 28 : pos + 30], "little")
            if data[pos + 46 : pos + 46 + name_len] == info.filename.encode():
                data[pos + 24 : pos + 28] = size.to_bytes(4, "little")
            pos = data.find(sig, pos + 4)
        dst.write_bytes(bytes(data))
        return dst

    return make


def _config(text: str):
    def make(tmp):
        path = tmp / "c.toml"
        path.write_text(text)
        return path

    return make


def _copy(src: Path, name: str):
    def make(tmp):
        shutil.copy(src, tmp / name)
        return tmp / name

    return make


def _set(*keys, value):
    def fn(doc):
        t = doc
        for k in keys[:-1]:
            t = t[k]
        t[keys[-1]] = value

    return fn


# ----------------------------------------------------------------------------- the corpus
# Each case: id -> (make(tmp) -> input path or None, argv(tmp, path) -> list, expected text, marks)
CASES: dict[str, tuple] = {}


def case(name, make, argv, expect, *marks):
    assert name not in CASES, name
    CASES[name] = (make, argv, expect, marks)


def show(tmp, p):
    return ["show", p]


def export(tmp, p):
    return ["export", p]


def check(tmp, p):
    return ["check", p, "--only-spec", "freezing"]


# Trees: exact types, no unknown keys, canonical slots, caps, regular files.
for cmd in (show, export, check):
    c = cmd.__name__
    case(
        f"{c}-tree-string-threshold",
        _tree(lambda d: d["nodes"]["threshold"].__setitem__(0, "0.5")),
        cmd,
        r'nodes.threshold\[0\]: expected a number with a point, got "0.5"',
    )
    case(
        f"{c}-tree-format-version-float",
        _tree(_set("format_version", value=1.0)),
        cmd,
        "format_version: unknown format version 1.0",
    )
    case(
        f"{c}-tree-unknown-top-key", _tree(_set("comment", value="hi")), cmd, "comment: unknown key"
    )
    case(
        f"{c}-tree-unknown-node-key",
        _tree(_set("nodes", "weight", value=[])),
        cmd,
        "nodes.weight: unknown key",
    )
    case(
        f"{c}-tree-leaf-feature-junk",
        _tree(lambda d: d["nodes"]["feature"].__setitem__(_leaf(d), 7)),
        cmd,
        r"nodes.feature\[\d+\]: a leaf has feature 7; the canonical value is -1",
    )
    case(
        f"{c}-tree-leaf-threshold-junk",
        _tree(lambda d: d["nodes"]["threshold"].__setitem__(_leaf(d), 2.5)),
        cmd,
        r"a leaf has threshold 2.5",
    )
    case(
        f"{c}-tree-leaf-negative-zero",
        _tree(lambda d: d["nodes"]["threshold"].__setitem__(_leaf(d), -0.0)),
        cmd,
        r"a leaf has threshold -0.0",
    )
    case(
        f"{c}-tree-internal-action-junk",
        _tree(lambda d: d["nodes"]["action"].__setitem__(_internal(d), 2)),
        cmd,
        r"an internal node has action 2",
    )
    case(
        f"{c}-tree-bool-child",
        _tree(lambda d: d["nodes"]["left"].__setitem__(_leaf(d), True)),
        cmd,
        r"expected an integer, got true",
    )
    case(
        f"{c}-tree-float-child",
        _tree(lambda d: d["nodes"]["left"].__setitem__(0, 1.0)),
        cmd,
        r"nodes.left\[0\]: expected an integer, got 1.0",
    )
    case(
        f"{c}-tree-missing-provenance",
        _tree(lambda d: d.pop("provenance")),
        cmd,
        "provenance: missing key",
    )
    case(
        f"{c}-tree-duplicate-key",
        _raw_tree('{"format": "xain-tree", "format": "x"}'),
        cmd,
        "key 'format' appears twice",
    )
    case(
        f"{c}-tree-nested-200k",
        _raw_tree("[" * 200_000 + "]" * 200_000),
        cmd,
        "JSON nested more than 64 deep",
    )
    case(f"{c}-tree-nan", _raw_tree('{"a": NaN}'), cmd, "NaN is not allowed")
    case(
        f"{c}-tree-edited",
        _tree(lambda d: d["nodes"]["threshold"].__setitem__(0, 0.125), rehash=False),
        cmd,
        "content_hash: content hash .* does not match",
    )
    case(
        f"{c}-tree-500k-chain", _chain_tree(249_999), cmd, "249999 deep, more than the limit of 128"
    )
    case(f"{c}-tree-is-a-directory", lambda tmp: tmp, cmd, "not a regular file")
    case(f"{c}-tree-is-dev-zero", lambda tmp: Path("/dev/zero"), cmd, "not a regular file")
    case(f"{c}-tree-missing", lambda tmp: tmp / "nope.json", cmd, "No such file")
    case(
        f"{c}-tree-custom-schema-unknown",
        _tree(_set("schema", "name", value="greenhouse")),
        cmd,
        "unknown schema 'greenhouse'",
    )
    case(
        f"{c}-tree-bad-utf8",
        lambda tmp: (tmp / "t.json").write_bytes(b'{"a": "\xff"}') and tmp / "t.json",
        cmd,
        "not UTF-8|not valid JSON",
    )

# Options of show/export and outputs.
case(
    "export-decimals-negative",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "--decimals", "-3"],
    "--decimals: must be at least 0",
)
case(
    "export-decimals-huge",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "--decimals", "100000"],
    "--decimals: must be at most 17",
)
case(
    "export-decimals-not-int",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "--decimals", "2.5"],
    "expected an integer",
)
case(
    "export-output-is-input",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "-o", p],
    "would overwrite the input",
)
case(
    "export-output-hard-link",
    _copy(TREE, "t.json"),
    lambda tmp, p: (os.link(p, tmp / "l.txt"), ["export", p, "-o", tmp / "l.txt"])[1],
    "would overwrite the input",
)
case(
    "export-output-is-dir",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "-o", tmp],
    "exists and is not a regular file",
)
case(
    "export-output-empty",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "-o", ""],
    "-o is an empty path",
)
case(
    "export-output-proc", _copy(TREE, "t.json"), lambda tmp, p: ["export", p, "-o", "/proc/x"], "-o"
)
case(
    "export-output-no-folder",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "-o", tmp / "nodir" / "x.txt"],
    "the folder of -o does not exist",
)
case(
    "export-sklearn-output-is-input",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["export", p, "--to", "sklearn", "-o", p],
    "would overwrite the input",
)
case(
    "show-schema-unknown",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["show", p, "-s", "greenhouse"],
    "unknown schema 'greenhouse'",
)
case(
    "import-output-is-model",
    lambda tmp: (tmp / "m.skops").write_bytes(b"x") and tmp / "m.skops",
    lambda tmp, p: ["import", p, "-s", "crowdnav", "-o", p],
    "would overwrite the input",
)
case(
    "import-model-not-skops",
    lambda tmp: (tmp / "m.skops").write_bytes(b"junk") and tmp / "m.skops",
    lambda tmp, p: ["import", p, "-s", "crowdnav", "-o", tmp / "t.json"],
    "not a readable skops file",
)

# Schemas (read by import -s and show -s).
for name, old, new, expect in [
    (
        "name-format-width",
        'name_format = "occ[{frame}][r{row}][c{col}]"',
        'name_format = "{row:999999999}{frame}{col}"',
        "width in {row:999999999} is over 99",
    ),
    (
        "name-format-attribute",
        'name_format = "occ[{frame}][r{row}][c{col}]"',
        'name_format = "{row.real}{frame}{col}"',
        "field {row.real} is not allowed",
    ),
    ("nan-bound", "high = 20.0", "high = nan", "expected a finite number"),
    ("inf-bound", "high = 20.0", "high = inf", "expected a finite number"),
    ("unknown-key", 'name = "crowdnav"', 'name = "crowdnav"\nnmae = "x"', "nmae: unknown key"),
    ("huge-grid", "rows = 7", "rows = 100000000", "at most 100,000 cells"),
    (
        "nested-arrays",
        'name = "crowdnav"',
        'name = "crowdnav"\nx = ' + "[" * 5000 + "]" * 5000,
        "nested too deeply|unknown key",
    ),
]:
    case(
        f"schema-{name}",
        _text(SCHEMA, old, new, "s.toml"),
        lambda tmp, p: ["import", tmp / "m.skops", "-s", p, "-o", tmp / "t.json"],
        expect,
    )
case(
    "schema-not-regular",
    lambda tmp: Path("/dev/zero"),
    lambda tmp, p: ["show", TREE, "-s", p],
    "not a regular file",
)

# Training configs.
for name, text, expect in [
    ("misspelled-key", CONFIG + "[eval]\nepisods = 3\n", r"eval.episods: unknown key"),
    ("misspelled-top-key", "max_wall_minute = 10\n" + CONFIG, r"1:1: max_wall_minute: unknown key"),
    (
        "max-wall-nan",
        "max_wall_minutes = nan\n" + CONFIG,
        r"1:1: max_wall_minutes: expected a finite number",
    ),
    ("max-wall-inf", "max_wall_minutes = inf\n" + CONFIG, r"expected a finite number"),
    ("n-epochs-zero", CONFIG + "n_epochs = 0\n", r"ppo.n_epochs: must be positive"),
    (
        "net-arch-huge",
        CONFIG + "[policy]\nnet_arch = [200000, 200000]\n",
        r"policy.net_arch: expected 1 to 8 layer sizes",
    ),
    (
        "n-envs-huge",
        CONFIG.replace("n_envs = 2", "n_envs = 100000"),
        r"env.n_envs: must be positive and at most 64",
    ),
    (
        "timesteps-huge",
        CONFIG.replace("1000", "10000000000000"),
        r"total_timesteps: must be positive and at most",
    ),
    (
        "eval-episodes-huge",
        CONFIG + "[eval]\nepisodes = 100000000\n",
        r"eval.episodes: must be positive and at most",
    ),
    ("seed-negative", "seed = -1\n" + CONFIG, r"seed: must be at least 0"),
    ("gamma-over-one", CONFIG + "gamma = 2.0\n", r"ppo.gamma: must be at least 0\S* and at most 1"),
    ("env-import", CONFIG.replace("n_envs = 2", 'n_envs = 2\nimport = "os"'), r"env.import"),
    ("env-id-module", CONFIG.replace('"CartPole-v1"', '"os:Env"'), r"env.id: unknown env id"),
    (
        "teacher-module",
        CONFIG + "[pretrain]\nteacher = 'os:getcwd'\n",
        r"pretrain.teacher: unknown teacher",
    ),
    (
        "pretrain-episodes-zero",
        CONFIG + "[pretrain]\nteacher = 'reactive'\nepisodes = 0\n",
        r"pretrain.episodes: must be positive",
    ),
    (
        "profile-typo",
        CONFIG + "[profiles.quick]\ntotal_timestep = 3\n",
        r"profiles.quick.total_timestep: unknown key",
    ),
    ("not-toml", "x = [\n", r"not valid TOML"),
    ("nested-arrays", "x = " + "[" * 5000 + "]" * 5000 + "\n", r"nested too deeply|unknown key"),
]:
    case(
        f"config-{name}",
        _config(text),
        lambda tmp, p: [
            "train",
            "--config",
            p,
            "-o",
            tmp / "e.zip",
            "--checkpoint-dir",
            tmp / "ck",
        ],
        expect,
    )
case(
    "config-not-regular",
    lambda tmp: Path("/dev/zero"),
    lambda tmp, p: ["train", "--config", p, "-o", tmp / "e.zip"],
    "not a regular file",
)
case(
    "train-output-is-config",
    _config(CONFIG),
    lambda tmp, p: ["train", "--config", p, "-o", p, "--checkpoint-dir", tmp / "ck"],
    "would overwrite the input",
)
case(
    "train-seed-negative",
    None,
    lambda tmp, p: ["train", "--seed", "-1", "-o", tmp / "e.zip"],
    "--seed: must be at least 0",
)
case(
    "train-seed-huge",
    None,
    lambda tmp, p: ["train", "--seed", str(2**40), "-o", tmp / "e.zip"],
    "--seed: must be at most",
)
case(
    "train-timesteps-zero",
    None,
    lambda tmp, p: ["train", "--timesteps", "0", "-o", tmp / "e.zip"],
    "--timesteps: must be at least 1",
)
case(
    "train-timesteps-nan",
    None,
    lambda tmp, p: ["train", "--timesteps", "nan", "-o", tmp / "e.zip"],
    "--timesteps: expected an integer",
)

# Expert zips (extract reads them; eval too).
for name, make, expect in [
    (
        "net-arch-huge",
        _expert(_set("architecture", "net_arch", value=[200000, 200000])),
        "expert.json:architecture.net_arch: expected 1 to 8 layer sizes",
    ),
    (
        "net-arch-many-params",
        _expert(_set("architecture", "net_arch", value=[4096] * 8)),
        "parameters, over the limit",
    ),
    ("member-4gib", _expert_member_size(2**32 - 1), "policy.pt: member is 4096 MiB decompressed"),
    ("env-import", _expert(_set("env", "import", value="os")), "expert.json:env.import"),
    (
        "env-id-module",
        _expert(_set("env", "id", value="os:Env")),
        "expert.json:env.id: unknown env id",
    ),
    (
        "format-version-float",
        _expert(_set("format_version", value=1.0)),
        "unknown format version 1.0",
    ),
    (
        "n-actions-huge",
        _expert(_set("n_actions", value=10**9)),
        "n_actions: expected an integer from 1 to",
    ),
    ("observation-huge", _expert(_set("observation", "shape", value=[10**9])), "observation.shape"),
    (
        "nested-json",
        _expert(members={"trainer.json": "[" * 100_000 + "]" * 100_000}),
        "trainer.json: JSON nested more than 64 deep",
    ),
    (
        "nan-json",
        _expert(members={"trainer.json": '{"a": NaN}'}),
        "trainer.json: NaN is not allowed",
    ),
    (
        "not-a-zip",
        lambda tmp: (tmp / "e.zip").write_bytes(b"PK junk") and tmp / "e.zip",
        "not a zip archive",
    ),
]:
    case(
        f"expert-{name}",
        make,
        lambda tmp, p: ["extract", p, "--quick", "-o", tmp / "t.json"],
        expect,
    )
case(
    "expert-not-regular",
    lambda tmp: Path("/dev/zero"),
    lambda tmp, p: ["extract", p, "-o", tmp / "t.json"],
    "not a regular file",
)
case(
    "extract-log-is-expert",
    _copy(EXPERT, "e.zip"),
    lambda tmp, p: ["extract", p, "--log", p, "-o", tmp / "t.json"],
    "--log would overwrite the input",
)
case(
    "extract-output-is-expert",
    _copy(EXPERT, "e.zip"),
    lambda tmp, p: ["extract", p, "-o", p],
    "-o would overwrite the input",
)
case(
    "extract-log-is-output",
    _copy(EXPERT, "e.zip"),
    lambda tmp, p: ["extract", p, "--log", tmp / "t.json", "-o", tmp / "t.json"],
    "--log would overwrite the input",
)
case(
    "extract-output-no-folder",
    _copy(EXPERT, "e.zip"),
    lambda tmp, p: ["extract", p, "-o", tmp / "nodir" / "t.json"],
    "the folder of -o does not exist",
)
for opt, value, expect in [
    ("--max-leaves", "1", "--max-leaves: must be at least 2"),
    ("--max-leaves", "10000000", "--max-leaves: must be at most"),
    ("--max-depth", "0", "--max-depth: must be at least 1"),
    ("--max-depth", "1000", "--max-depth: must be at most 128"),
    ("--iterations", "0", "--iterations: must be at least 1"),
    ("--episodes", "0", "--episodes: must be at least 1"),
    ("--episodes", "1000000000", "--episodes: must be at most"),
    ("--eval-episodes", "-1", "--eval-episodes: must be at least 1"),
    ("--max-samples", "0", "--max-samples: must be at least 1"),
    ("--report-episodes", "0", "--report-episodes: must be at least 1"),
    ("--seed", "-1", "--seed: must be at least 0"),
    ("--seed", "1e3", "--seed: expected an integer"),
]:
    case(
        f"extract{opt}={value}",
        _copy(EXPERT, "e.zip"),
        lambda tmp, p, o=opt, v=value: ["extract", p, o, v, "-o", tmp / "t.json"],
        expect,
    )
case(
    "eval-expert-net-arch-huge",
    _expert(_set("architecture", "net_arch", value=[200000, 200000])),
    lambda tmp, p: ["eval", p, "--scenario", "stage1", "--episodes", "1"],
    "net_arch",
)

# Specs (check --spec FILE): the spec language is helper "lang"'s.
for name, old, new, expect, *marks in [
    (
        "unknown-key",
        'name = "goal-ahead-idle"',
        'name = "goal-ahead-idle"\nnmae = 1',
        "unknown key|nmae",
    ),
    (
        "nested-parens-5000",
        "goal_dist >= d_min",
        "(" * 5000 + "goal_dist >= d_min" + ")" * 5000,
        "nest|longer than",
    ),
    ("literal-overflow", "goal_dist >= d_min", "goal_dist < 1e999999", "finite|range|large"),
    ("parameter-default-nan", "default = 0.2", "default = nan", "finite|nan"),
]:
    case(
        f"spec-{name}",
        _text(SPEC, old, new, "s.toml"),
        lambda tmp, p: ["check", TREE, "--only-spec", p],
        expect,
        *marks,
    )
case(
    "spec-not-regular",
    lambda tmp: Path("/dev/zero"),
    lambda tmp, p: ["check", TREE, "--only-spec", p],
    "not a regular file",
)

# check options and outputs: helper "checkcore"'s.
for opt, value, expect, *marks in [
    ("--timeout", "inf", "--timeout: .*finite"),
    ("--timeout", "nan", "--timeout: .*finite"),
    ("--timeout", "-1", "--timeout"),
    ("--timeout", "x", "--timeout"),
    ("--show", "-2", "--show"),
    ("--param", "goal-ahead-idle.bearing_max=nan", "bearing_max"),
]:
    case(
        f"check{opt}={value}",
        None,
        lambda tmp, p, o=opt, v=value: ["check", TREE, "--only-spec", "goal-ahead-idle", o, v],
        expect,
        *marks,
    )
# fix options: helper "repair"'s; the same parsers as check's.
for opt, value, expect in [
    ("--timeout", "inf", "--timeout: .*finite"),
    ("--timeout", "nan", "--timeout: .*finite"),
    ("--timeout", "0", "--timeout: must be more than 0"),
    ("--seed", "-1", "--seed: must be at least 0"),
    ("--seed", "1e3", "--seed: expected an integer"),
    ("--seed", str(2**32), "--seed: must be at most"),
    ("--show", "-5", "--show: must be at least 0"),
    ("--episodes", "0", "--episodes: must be at least 1"),
    ("--episodes", "1000000000", "--episodes: must be at most"),
    ("--max-growth", "0.5", "--max-growth: must be at least 1"),
    ("--max-growth", "inf", "--max-growth: .*finite"),
    ("--window", "0", "--window: must be at least 1"),
]:
    case(
        f"fix{opt}={value}",
        None,
        lambda tmp, p, o=opt, v=value: ["fix", TREE, o, v, "-o", tmp / "out.json"],
        expect,
    )
case(
    "check-output-is-tree",
    _copy(TREE, "t.json"),
    lambda tmp, p: ["check", p, "-o", p],
    "overwrite",
)
case(
    "check-certificate-is-tree",
    _copy(TREE.parent / "handbuilt_repaired.json", "t.json"),
    lambda tmp, p: ["check", p, "--certificate", p],
    "overwrite",
)

# Scenarios and eval options: helper "metrics"'s.
for name, old, new, expect, *marks in [
    (
        "pedestrians-100000",
        "[[random_pedestrians]]\ncount = 4",
        "[[random_pedestrians]]\ncount = 100000",
        "random_pedestrians.*count",
    ),
    (
        "obstacles-10000000",
        "size = [0.3, 1.2]\ncount = 4",
        "size = [0.3, 1.2]\ncount = 10000000",
        "random_obstacles.*count",
    ),
    ("unknown-key", "max_steps = 500", "max_steps = 500\nmax_stpes = 3", "unknown key"),
    ("nan", "max_steps = 500", "max_steps = nan", "max_steps"),
]:
    case(
        f"scenario-{name}",
        _text(SCENARIO, old, new, "sc.toml"),
        lambda tmp, p: ["eval", "baseline", "--scenario", p, "--episodes", "1"],
        expect,
        *marks,
    )
for opt, value, expect, *marks in [
    ("--episodes", "0", "--episodes"),
    ("--episodes", "1000000000", "--episodes"),
    ("--seed", "-1", "--seed"),
]:
    case(
        f"eval{opt}={value}",
        None,
        lambda tmp, p, o=opt, v=value: ["eval", "baseline", "--scenario", "stage1", o, v],
        expect,
        *marks,
    )
case(
    "eval-json-no-folder",
    None,
    lambda tmp, p: [
        "eval",
        "baseline",
        "--scenario",
        "stage1",
        "--episodes",
        "1",
        "--json",
        tmp / "nodir" / "x.json",
    ],
    "folder",
)

# Numeric options of replay, simtest, table and verify-certificate: refused by the one
# option parser before any file is read (the paths named need not exist).
for cmd, argv, opt, value, expect in [
    ("replay", ["replay", TREE, "--report", "r.json"], "--steps", "0", "--steps: must be at least 1"),
    ("replay", ["replay", TREE, "--report", "r.json"], "--steps", "1000001", "--steps: must be at most"),
    ("replay", ["replay", TREE, "--report", "r.json"], "--steps", "2.5", "--steps: expected an integer"),
    ("replay", ["replay", TREE, "--report", "r.json"], "--index", "-1", "--index: must be at least 0"),
    ("replay", ["replay", TREE, "--report", "r.json"], "--index", "x", "--index: expected an integer"),
    ("simtest", ["simtest", "baseline"], "--examples", "0", "--examples: must be at least 1"),
    ("simtest", ["simtest", "baseline"], "--examples", "1000000", "--examples: must be at most"),
    ("simtest", ["simtest", "baseline"], "--jobs", "0", "--jobs: must be at least 1"),
    ("simtest", ["simtest", "baseline"], "--jobs", "65", "--jobs: must be at most"),
    ("simtest", ["simtest", "baseline"], "--seed", "-1", "--seed: must be at least 0"),
    ("simtest", ["simtest", "baseline"], "--seed", "nan", "--seed: expected an integer"),
    ("table", ["table", "-o", "out"], "--episodes", "0", "--episodes: must be at least 1"),
    ("table", ["table", "-o", "out"], "--episodes", "10001", "--episodes: must be at most"),
    ("table", ["table", "-o", "out"], "--seed", "-1", "--seed: must be at least 0"),
    ("table", ["table", "-o", "out"], "--seed", "1e3", "--seed: expected an integer"),
    ("verify-certificate", ["verify-certificate", "c.json"], "--timeout", "0", "--timeout: must be more than 0"),
    ("verify-certificate", ["verify-certificate", "c.json"], "--timeout", "inf", "--timeout: expected a finite number"),
    ("verify-certificate", ["verify-certificate", "c.json"], "--timeout", "-5", "--timeout: must be more than 0"),
    ("verify-certificate", ["verify-certificate", "c.json"], "--timeout", "x", "--timeout: expected a number"),
]:  # fmt: skip
    case(
        f"{cmd}{opt}={value}",
        None,
        lambda tmp, p, a=argv, o=opt, v=value: [*a, o, v],
        expect,
    )

#: Cases that, until fixed, allocate tens of GiB or run for hours: they run in a
#: subprocess with a 4 GiB address-space limit and a time limit, so that an
#: unfixed one fails (as its xfail expects) without harming the machine.
GUARDED = {
    "scenario-pedestrians-100000",
    "scenario-obstacles-10000000",
    "eval--episodes=1000000000",
}
GUARD_SECONDS = 20


# ----------------------------------------------------------------------------- the test
def _snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _params():
    for name, (make, argv, expect, marks) in CASES.items():
        yield pytest.param(name, make, argv, expect, id=name, marks=marks)


def _guarded_run(args):
    import resource
    import subprocess
    import sys

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, 4 * 2**30))

    try:
        proc = subprocess.run(
            [sys.executable, "-m", "xain_verify", *args],
            capture_output=True,
            text=True,
            timeout=GUARD_SECONDS,
            preexec_fn=limit,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"still running after {GUARD_SECONDS} s")
    return proc.returncode, proc.stderr


@pytest.mark.parametrize(("name", "make", "argv", "expect"), list(_params()))
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, name, make, argv, expect):
    import re

    path = make(tmp_path) if make is not None else None
    args = [str(a) for a in argv(tmp_path, path)]
    before = _snapshot(tmp_path)
    if name in GUARDED:
        code, err = _guarded_run(args)
    else:
        code = main(args)
        _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert re.search(expect, lines[0]), lines[0]
    assert _snapshot(tmp_path) == before  # inputs byte-identical, no output written


@pytest.mark.parametrize(
    "name",
    [
        "show-tree-nested-200k",
        "export-tree-string-threshold",
        "config-max-wall-nan",
        "export-output-is-input",
    ],
)
def test_corpus_through_the_console_entry_point(tmp_path, name):
    """A few cases as real processes: the exit status the shell sees."""
    import re

    make, argv, expect, _ = CASES[name]
    path = make(tmp_path) if make is not None else None
    before = _snapshot(tmp_path)
    code, _, err = run_cli(*argv(tmp_path, path))
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert re.search(expect, err) and "Traceback" not in err
    assert _snapshot(tmp_path) == before
