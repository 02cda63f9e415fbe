"""``xain-verify fix``: certified output, provenance, bad input, conflicts, --eval."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from support import REPO, run_cli

from xain_verify import TreePolicy
from xain_verify.repair import fix
from xain_verify.verify import check

HANDBUILT = REPO / "trees/examples/handbuilt.json"
MVIPER = REPO / "trees/crowdnav/mviper.json"
TINY = REPO / "tests/data/verify_tiny.toml"

SPEC_HEAD = 'name = "s"\ndescription = "d"\nschemas = ["crowdnav"]\n'


def _spec(tmp_path, body: str, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(SPEC_HEAD + body)
    return p


def test_fix_handbuilt_is_certified_with_provenance_and_certificate(tmp_path):
    out, cert, rep = tmp_path / "fixed.json", tmp_path / "c.json", tmp_path / "r.json"
    code, stdout, err = run_cli("fix", HANDBUILT, "-o", out, "--certificate", cert, "--report", rep)
    assert code == 0, err
    # Leaf 18 (stop, obstacle ahead at t and t-1) splits on the previous action (rules
    # 1-2 keep a turn on the spot going), never on the specs' domain constraint
    # (goal_dist > 0.3: no state outside it occurs); its stillness is decided over the
    # rest of the leaf, as the paper's whole-leaf fix does.
    assert "1 of 19 nodes modified; 1 leaves split, 0 sharing a patch (+6 nodes" in stdout
    assert "leaf 18 [freezing#1, freezing#2, freezing#3]: stop -> subtree" in stdout
    fixed = TreePolicy.load(out)
    parent = TreePolicy.load(HANDBUILT)
    prov = fixed.provenance
    assert prov["method"] == "repair"
    assert prov["parent"]["content_hash"] == parent.content_hash
    (change,) = prov["changes"]
    assert change["leaf"] == 18 and change["old_action"] == "stop"
    assert "goal_dist" not in json.dumps(change["new"]) and change["nodes_added"] == 6
    assert change["specs"] == ["freezing"]
    assert change["rules"] == ["freezing#1", "freezing#2", "freezing#3"]
    assert any("decided at the part's known obstacles" in a for a in change["decided_over_box"])
    assert json.loads(cert.read_text())["trees"][0]["content_hash"] == fixed.content_hash
    assert run_cli("check", out)[0] == 0
    # Where the scene is still: a robot already turning right on the spot keeps turning
    # right (rule 2); otherwise the same action as the paper's whole-leaf fix (the
    # hand-repaired twin, rotate-left: the obstacle is on the right); everywhere else,
    # the original tree's action.
    twin = TreePolicy.load(REPO / "trees/examples/handbuilt_repaired.json")
    schema = parent.schema
    X = schema.sample(20_000, random_state=0)
    X[:, 73:143] = X[:, 3:73]
    X[:, 143:213] = X[:, 3:73]  # still: three equal frames
    X = X[X[:, 0] > 0.3]  # the specs assume goal_dist > 0.3
    right = np.isin(
        X[:, 2], [schema.action_index(a) for a in ("rotate-right", "slow-rotate-right")]
    )
    in_leaf = parent.apply(X) == 18
    assert right.any() and (in_leaf & right).any() and (in_leaf & ~right).any()
    assert np.array_equal(fixed.predict(X[~right]), twin.predict(X[~right]))
    assert (fixed.predict(X[in_leaf & right]) == schema.action_index("rotate-right")).all()
    Y = schema.sample(20_000, random_state=1)
    moved = parent.apply(Y) != 18
    assert np.array_equal(fixed.predict(Y[moved]), parent.predict(Y[moved]))


def test_split_moving_keeps_stop_where_a_known_obstacle_moved(tmp_path):
    out = tmp_path / "fixed.json"
    code, _, err = run_cli("fix", HANDBUILT, "-o", out, "--split-moving")
    assert code == 0, err
    # Also split on the frame the path leaves open: where the obstacle ahead was not
    # there at t-2 the scene moves and stop is allowed.
    fixed = TreePolicy.load(out)
    (change,) = fixed.provenance["changes"]
    assert fixed.provenance["split_moving"] is True
    assert "occ[t-2][r0][c4]" in json.dumps(change["new"])
    # The moving part keeps stop: the obstacle ahead was not there at t-2.
    schema = fixed.schema
    x = np.zeros(schema.n_features, np.float32)
    x[0], x[2] = 2.0, schema.action_index("rotate-left")
    x[schema.grid.index(0, 0, 4)] = x[schema.grid.index(1, 0, 4)] = 1
    assert fixed.predict(x[None])[0] == schema.action_index("stop")
    x[schema.grid.index(2, 0, 4)] = 1  # still: rule 1 keeps the left turn going
    assert fixed.predict(x[None])[0] == schema.action_index("rotate-left")
    assert run_cli("check", out)[0] == 0


def test_fix_json_summary(tmp_path):
    code, stdout, _ = run_cli("fix", HANDBUILT, "-o", tmp_path / "f.json", "--format", "json")
    doc = json.loads(stdout)
    assert code == 0 and doc["verdict"] == "certified"
    assert doc["summary"]["nodes_modified"] == 1 and doc["summary"]["nodes_after"] == 25
    assert doc["summary"]["line"].startswith("1 of 19 nodes modified")


def _bad(tmp_path, *args):
    out = tmp_path / "out.json"
    code, stdout, err = run_cli("fix", *args, "-o", out)
    assert code == 2, (stdout, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert not out.exists()
    return lines[0]


def test_output_equal_to_input_is_refused(tmp_path):
    tree = tmp_path / "t.json"
    shutil.copy(HANDBUILT, tree)
    before = tree.read_bytes()
    code, _, err = run_cli("fix", tree, "-o", tree)
    assert code == 2 and "would overwrite the input" in err
    assert tree.read_bytes() == before


def test_spec_without_repair_table_is_refused(tmp_path):
    spec = _spec(tmp_path, 'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n')
    line = _bad(tmp_path, HANDBUILT, "--only-spec", spec)
    assert "has no [repair] table" in line and str(spec) in line


def test_repair_action_the_schema_lacks_is_located(tmp_path):
    spec = _spec(
        tmp_path,
        'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "jump"\n',
    )
    line = _bad(tmp_path, HANDBUILT, "--only-spec", spec)
    assert f"{spec}:10:11" in line and "no action 'jump'" in line


def test_guard_that_does_not_type_check_is_located(tmp_path):
    spec = _spec(
        tmp_path,
        'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\nwhen = "goal_dist + 1"\naction = "rotate-left"\n',
    )
    line = _bad(tmp_path, HANDBUILT, "--only-spec", spec)
    assert f"{spec}:10:19" in line and "must be true or false" in line


def test_repair_action_forbidden_by_its_own_spec_is_refused(tmp_path):
    spec = _spec(
        tmp_path,
        'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "stop"\n',
    )
    line = _bad(tmp_path, HANDBUILT, "--only-spec", spec)
    assert "forbidden by the spec itself" in line


def test_schema_lacking_a_tag_a_rule_needs(tmp_path):
    tree = TreePolicy(schema=TINY, left=[-1], right=[-1], feature=[-1], threshold=[0.0], action=[1])
    path = tmp_path / "tiny.json"
    tree.save(path)
    spec = tmp_path / "tiny_spec.toml"
    spec.write_text(
        'name = "t"\ndescription = "d"\nschemas = ["verify-tiny"]\n'
        'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "tagged(slow)"\n'
    )
    line = _bad(tmp_path, path, "-s", TINY, "--only-spec", spec)
    assert "has tag 'slow'" in line and f"{spec}:10:18" in line


def test_contradictory_specs_exit_1_with_a_witness_and_write_nothing(tmp_path):
    # Still scene: `s` forbids stop, `b` every action but stop: no action fits.
    a = _spec(
        tmp_path,
        'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "rotate-left"\n',
        "a.toml",
    )
    b = tmp_path / "b.toml"
    b.write_text(
        'name = "b"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'condition = "moving_cells < 1"\nforbidden = "actions - tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "stop"\n'
    )
    out = tmp_path / "out.json"
    code, stdout, err = run_cli("fix", HANDBUILT, "--only-spec", a, "--only-spec", b, "-o", out)
    assert code == 1, (stdout, err)
    assert "conflict at leaf" in stdout and "witness" in stdout
    # Which spec forbids which action at the witness.
    assert "stop: s;" in stdout and "rotate-left: b;" in stdout
    assert not out.exists()


def test_clashing_rules_use_an_action_every_spec_allows(tmp_path):
    # `s` proposes rotate-left, `b` forbids it: not a conflict, since rotate-right (and
    # more) satisfies both; the change record says the rules were overridden.
    a = _spec(
        tmp_path,
        'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "rotate-left"\n',
        "a.toml",
    )
    b = tmp_path / "b.toml"
    b.write_text(
        'name = "b"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'condition = "moving_cells < 1"\nforbidden = "tagged(left)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "stop"\n'
    )
    result = fix(TreePolicy.load(HANDBUILT), [a, b])
    assert result.exit_code == 0 and result.conflict is None
    notes = [n for c in result.changes for n in c["decided_over_box"]]
    assert any("s rule 1 proposes rotate-left" in n and "allowed by every spec" in n for n in notes)


def test_fix_shipped_tree_keeps_unflagged_leaves_and_certifies():
    tree = TreePolicy.load(MVIPER)
    flagged = {v.leaf for r in check(tree).trees[0].results for v in r.violations}
    result = fix(tree)
    assert result.exit_code == 0
    assert check(result.tree).exit_code == 0
    new = result.tree
    assert new.node_count == result.summary["nodes_after"]
    # Round 1 rewrote exactly the flagged leaves (ids of the input tree).
    assert {c["leaf"] for c in result.changes if c["round"] == 1} == flagged
    # States routed to unflagged leaves keep their action (sampled states).
    X = tree.schema.sample(20_000, random_state=0)
    old_leaf = tree.apply(X)
    mask = ~np.isin(old_leaf, sorted(flagged))
    assert np.array_equal(new.predict(X[mask]), tree.predict(X[mask]))


@pytest.mark.slow
def test_eval_prints_both_rows_on_the_same_seeds(tmp_path):
    code, stdout, err = run_cli(
        "fix", HANDBUILT, "-o", tmp_path / "f.json", "--eval", "stage1", "--episodes", "3"
    )
    assert code == 0, err
    assert "same seeds for both trees" in stdout
    assert "original" in stdout and "fixed" in stdout
