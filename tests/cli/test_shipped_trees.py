"""The release gate on the project itself: every shipped tree has its documented verdict.

``trees/expected.toml`` lists each shipped tree with the verdict and the number of
violating leaves per spec; the repaired trees must be certified, the unrepaired ones
must fail the gate exactly as documented.
"""

import json
import tomllib

import pytest
from support import REPO, run_cli

from xain_verify.verify import available_specs, load_spec

TREES = REPO / "trees"
EXPECTED = tomllib.loads((TREES / "expected.toml").read_text())["tree"]


def _shipped_tree_files() -> set[str]:
    out = set()
    for p in TREES.rglob("*.json"):
        try:
            doc = json.loads(p.read_text())
        except ValueError:
            continue
        if isinstance(doc, dict) and doc.get("format") == "xain-tree":
            out.add(p.relative_to(TREES).as_posix())
    return out


def test_every_shipped_tree_is_listed():
    assert _shipped_tree_files() == {e["path"] for e in EXPECTED}


@pytest.mark.parametrize("entry", EXPECTED, ids=[e["path"] for e in EXPECTED])
def test_shipped_tree_has_its_documented_verdict(entry):
    code, out, err = run_cli("check", TREES / entry["path"], "--format", "json")
    doc = json.loads(out)
    assert doc["verdict"] == entry["verdict"], err
    assert code == {"certified": 0, "violated": 1}[entry["verdict"]]
    (tree,) = doc["trees"]
    got = {s["name"]: len(s["violations"]) for s in tree["specs"]}
    schema = tree["schema"] if isinstance(tree["schema"], str) else tree["schema"]["name"]
    shipped = {n for n in available_specs() if schema in load_spec(n).schemas}
    assert set(got) == shipped  # every applicable shipped spec was checked
    want = {name: entry.get("violating", {}).get(name, 0) for name in shipped}
    assert got == want
