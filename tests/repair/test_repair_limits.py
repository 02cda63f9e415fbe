"""``fix``'s rules, provenance and limits: guards, flat provenance, node limits, no fixed point."""

import json

import numpy as np
from support import REPO, run_cli

from xain_verify import TreePolicy
from xain_verify.repair import _fix, fix
from xain_verify.verify import check

HANDBUILT = REPO / "trees/examples/handbuilt.json"
MVIPER = REPO / "trees/crowdnav/mviper.json"
HEAD = 'name = "g"\ndescription = "d"\nschemas = ["crowdnav"]\n'


def test_a_rule_applies_only_where_its_guard_holds(tmp_path):
    # The only rule needs goal_dist > 5: the still states of the stop leaf nearer than
    # that are covered by no rule, so fix stops with such a state (never `forward` there).
    spec = tmp_path / "g.toml"
    spec.write_text(
        HEAD + 'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\nwhen = "goal_dist > 5"\naction = "forward"\n'
    )
    result = fix(TreePolicy.load(HANDBUILT), [spec])
    assert int(result.exit_code) == 1
    c = result.conflict
    assert c.kind == "uncovered" and "no repair rule of spec 'g'" in c.reason
    x = c.witness
    assert x[0] <= 5  # goal_dist
    assert result.tree.apply(x[None])[0] == c.leaf
    code, out, _ = run_cli("fix", HANDBUILT, "--only-spec", spec, "-o", tmp_path / "o.json")
    assert code == 1 and "uncovered at leaf" in out and "witness" in out
    assert not (tmp_path / "o.json").exists()


def test_provenance_stays_flat_over_100_re_fixes(tmp_path):
    tree = fix(TreePolicy.load(HANDBUILT)).tree
    first = json.dumps(tree.provenance)
    for _ in range(100):
        tree = fix(tree).tree
    path = tmp_path / "t.json"
    tree.save(path)
    again = TreePolicy.load(path)
    prov = again.provenance
    assert prov["method"] == "repair" and len(prov["history"]) == 100
    assert prov["origin"] == TreePolicy.load(HANDBUILT).provenance
    # Nesting does not grow: every generation sits at the same depth.
    assert json.dumps(prov["history"][-1]["summary"]) == json.dumps(prov["summary"])
    assert json.loads(first)["changes"] == prov["history"][0]["changes"]
    assert run_cli("check", path)[0] == 0


def test_predicted_growth_past_the_limit_stops_before_the_re_check(tmp_path, monkeypatch):
    monkeypatch.setattr(_fix, "MAX_NODES", 1200)
    result = fix(TreePolicy.load(MVIPER))
    assert int(result.exit_code) == 1 and result.conflict.kind == "too large"
    assert result.conflict.reason.startswith("repair would exceed 1200 nodes")
    assert "see --max-growth" in result.conflict.reason
    assert result.rounds == 1 and result.tree.node_count == 999  # nothing was built


def test_max_growth_too_small_exits_1_and_writes_nothing(tmp_path):
    out = tmp_path / "o.json"
    code, stdout, err = run_cli("fix", MVIPER, "--max-growth", "1.01", "-o", out)
    assert code == 1, err
    assert "repair would exceed 1008 nodes (max_growth)" in stdout and not out.exists()


def test_no_fixed_point_names_the_leaves_and_a_witness():
    tree = TreePolicy.load(MVIPER)
    result = fix(tree, max_rounds=0)
    c = result.conflict
    assert int(result.exit_code) == 1 and c.kind == "no fixed point"
    assert len(c.leaves) == 356 and c.leaf in c.leaves  # the leaves check flags on mviper.json
    assert result.tree.apply(c.witness[None])[0] == c.leaf
    assert np.isfinite(c.witness).all()


def test_max_growth_relabels_whole_leaves_fewest_first():
    # Exact, leaf 18's patch adds 6 nodes; with at most 1.1 x 19 nodes it is relabelled
    # whole with an action every spec allows on its box: still certified.
    tree = TreePolicy.load(HANDBUILT)
    result = fix(tree, max_growth=1.1)
    assert int(result.exit_code) == 0 and result.tree.node_count <= 20
    (change,) = result.changes
    assert change["how"] == "whole leaf" and change["nodes_added"] == 0
    assert any("max_growth" in n for n in change["decided_over_box"])
    assert fix(tree).tree.node_count > 20  # the exact repair would not fit


def test_max_growth_coarsens_the_fewest_leaves_of_mviper_and_keeps_the_rest():
    tree = TreePolicy.load(MVIPER)
    exact = fix(tree)
    result = fix(tree, max_growth=2.5)
    assert int(result.exit_code) == 0 and result.tree.node_count <= 2.5 * 999
    assert check(result.tree).exit_code == 0
    marked = [c for c in result.changes if any("max_growth" in n for n in c["decided_over_box"])]
    assert 0 < len(marked) < len(result.changes)
    # Leaves no spec flagged keep their action, state by state (samples of their boxes).
    flagged = {c["leaf"] for c in result.changes}
    rng = np.random.default_rng(0)
    boxes = tree.leaf_boxes(domain=True)
    for leaf, lo, hi, empty in zip(boxes.leaves, boxes.low, boxes.high, boxes.empty, strict=True):
        if leaf in flagged or empty:
            continue
        x = rng.uniform(lo, hi, size=(20, lo.size)).astype(np.float32)
        x = np.where(tree.schema.integral, np.round(x), x).astype(np.float32)
        x = np.clip(x, lo, hi)
        keep = tree.apply(x) == leaf
        assert (result.tree.predict(x[keep]) == tree.action[leaf]).all()
    assert exact.tree.node_count > result.tree.node_count
