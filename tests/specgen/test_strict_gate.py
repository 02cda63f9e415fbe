"""The strict specs' release gate: `trees/expected.toml`'s [[strict]] verdicts hold.

Each tree is checked against every shipped spec of its schema, the default set
and ``specs/strict/``, as a user passes them (`--spec` for each file).
"""

import json
import tomllib

import pytest
from support import REPO, run_cli

from xain_verify.verify import available_specs, load_spec, specs_dir

TREES = REPO / "trees"
STRICT = tomllib.loads((TREES / "expected.toml").read_text())["strict"]


def _specs(schema: str) -> list:
    default = [n for n in available_specs() if schema in load_spec(n).schemas]
    strict = [p for p in sorted((specs_dir() / "strict").glob("*.toml"))]
    return default + [p for p in strict if schema in load_spec(p).schemas]


@pytest.mark.parametrize("entry", STRICT, ids=[e["path"] for e in STRICT])
def test_strict_verdicts(entry):
    schema = json.loads((TREES / entry["path"]).read_text())["schema"]
    schema = schema if isinstance(schema, str) else schema["name"]
    specs = _specs(schema)
    args = [a for s in specs for a in ("--spec", s)]
    code, out, err = run_cli("check", TREES / entry["path"], *args, "--format", "json")
    doc = json.loads(out)
    assert doc["verdict"] == entry["verdict"], err
    assert code == {"certified": 0, "violated": 1}[entry["verdict"]]
    got = {s["name"]: len(s["violations"]) for s in doc["trees"][0]["specs"]}
    names = {load_spec(s).name for s in specs}
    assert set(got) == names
    assert got == {n: entry.get("violating", {}).get(n, 0) for n in names}


def test_strict_footprint_specs_are_the_generated_ones(tmp_path):
    """specs/strict/footprint-*.toml are exactly what `spec footprint` writes today."""
    code, _, err = run_cli(
        "spec", "footprint", "-s", "crowdnav", "--tag", "forward", "-o", tmp_path
    )
    assert code == 0, err
    shipped = sorted((specs_dir() / "strict").glob("footprint-*.toml"))
    assert [p.name for p in shipped] == sorted(p.name for p in tmp_path.glob("*.toml"))
    for p in shipped:
        assert p.read_text() == (tmp_path / p.name).read_text(), p.name
