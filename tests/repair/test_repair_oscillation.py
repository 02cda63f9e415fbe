"""The oscillation fix (Algorithm 4): slow variants, whole-leaf and split cases, ``--z``,
float32-exact routing of the recorded states, re-verification and the CLI."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import REPO, run_cli
from support import alternating_tree as _alternating_tree  # LRLRL on the spot: leaves 1, 2 rotate

from xain_verify import TreePolicy, load_schema
from xain_verify.repair import alleviate_oscillation, best_split, fix_oscillation, slow_variant
from xain_verify.sim.oscillation import OscillationVisits

SCHEMA = load_schema("crowdnav")
N = SCHEMA.n_features
A = {a.name: a.index for a in SCHEMA.actions}
GOAL_BEARING = 1


def _tree(left_action="rotate-left", right_action="forward"):
    """Root: goal_bearing <= 0 -> leaf 1, else leaf 2."""
    return TreePolicy(
        schema="crowdnav",
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[GOAL_BEARING, 0, 0],
        threshold=[0.0, 0, 0],
        action=[0, A[left_action], A[right_action]],
    )


def _states(bearings, dist=None):
    X = np.zeros((len(bearings), N), np.float32)
    X[:, GOAL_BEARING] = np.asarray(bearings, np.float32)
    X[:, 0] = 3.0 if dist is None else np.asarray(dist, np.float32)
    return X


def _visits(flagged, inside, outside=None):
    outside = outside or {}
    return OscillationVisits(
        flagged=list(flagged),
        inside=inside,
        outside={k: outside.get(k, np.zeros((0, N), np.float32)) for k in inside},
        trajectories=[],
    )


def test_slow_variant_by_tags():
    pairs = {
        "forward-left": "slow-forward-left",
        "rotate-left": "slow-rotate-left",
        "forward-right": "slow-forward-right",
        "rotate-right": "slow-rotate-right",
    }
    for fast, slow in pairs.items():
        assert slow_variant(SCHEMA, A[fast]) == A[slow]
    for name in ("forward", "stop", *pairs.values()):
        assert slow_variant(SCHEMA, A[name]) is None


def test_leaf_whose_visits_all_oscillate_is_slowed_whole():
    tree = _tree()
    plan = alleviate_oscillation(tree, _visits([1], {1: _states([-0.5, -0.2])}))
    assert plan.tree.node_count == tree.node_count
    assert plan.tree.action.tolist() == [-1, A["slow-rotate-left"], A["forward"]]
    (c,) = plan.changes
    assert (c["leaf"], c["how"], c["old_action"], c["new"]) == (
        1,
        "whole leaf",
        "rotate-left",
        "slow-rotate-left",
    )
    prov = plan.tree.provenance
    assert prov["parent"]["content_hash"] == tree.content_hash
    assert prov["changes"][0]["leaf"] == 1


def test_mixed_leaf_is_split_and_z_slows_it_whole():
    tree = _tree()
    inside = _states([-0.9, -0.8, -0.7])
    outside = _states([-0.3, -0.2, -0.1])
    visits = _visits([1], {1: inside}, {1: outside})
    plan = alleviate_oscillation(tree, visits)
    (c,) = plan.changes
    assert c["how"] == "split" and c["feature"] == "goal_bearing"
    assert c["routed"] == {"slow": {"inside": 3, "outside": 0}, "kept": {"inside": 0, "outside": 3}}
    assert (plan.tree.predict(inside) == A["slow-rotate-left"]).all()
    assert (plan.tree.predict(outside) == A["rotate-left"]).all()
    assert plan.tree.node_count == tree.node_count + 2
    # The other leaf and its states are untouched.
    assert (plan.tree.predict(_states([0.5])) == A["forward"]).all()
    z = alleviate_oscillation(tree, visits, z=True)
    assert z.changes[0]["how"] == "whole leaf"
    assert (z.tree.predict(np.concatenate([inside, outside])) == A["slow-rotate-left"]).all()


def test_split_threshold_is_float32_exact_between_adjacent_float32_values():
    # Oscillating at a, not at the next float32 up: the float64 midpoint is not a
    # float32 value and would round up to b, sending b to the slow side.
    a = np.float32(-0.3)
    b = np.nextafter(a, np.float32(1))
    inside, outside = _states([a, a]), _states([b, b, -0.1])
    f, t, _ = best_split(inside, outside)
    assert f == GOAL_BEARING and t == float(a) and float(np.float32(t)) == t
    plan = alleviate_oscillation(_tree(), _visits([1], {1: inside}, {1: outside}))
    assert (plan.tree.predict(inside) == A["slow-rotate-left"]).all()
    assert (plan.tree.predict(outside) == A["rotate-left"]).all()


def test_leaves_without_a_slow_variant_are_left_alone_and_reported():
    tree = _tree(left_action="slow-rotate-left", right_action="forward")
    visits = _visits([1, 2], {1: _states([-0.5]), 2: _states([0.5])})
    plan = alleviate_oscillation(tree, visits, z=True)
    assert plan.changes == []
    assert np.array_equal(plan.tree.action, tree.action)
    assert {(s["leaf"], s["reason"]) for s in plan.skipped} == {
        (1, "already slow"),
        (2, "no slow variant"),
    }


def test_indistinguishable_states_follow_the_majority():
    tree = _tree()
    same = _states([-0.5])
    mostly = alleviate_oscillation(tree, _visits([1], {1: np.repeat(same, 2, 0)}, {1: same}))
    assert mostly.changes[0]["how"] == "whole leaf"
    rarely = alleviate_oscillation(tree, _visits([1], {1: same}, {1: np.repeat(same, 2, 0)}))
    assert rarely.changes == [] and "no test separates" in rarely.skipped[0]["reason"]


_f32 = st.floats(-1.0, 0.0, width=32, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(_f32, st.floats(0, 6, width=32), st.booleans()), min_size=2, max_size=40))
def test_recorded_states_are_routed_as_the_split_counted(rows):
    """Through the tree's own predict/apply: each recorded state lands on the side counted."""
    bearings, dists, osc = zip(*rows, strict=True)
    X = _states(bearings, dists)
    osc = np.array(osc)
    if osc.all() or not osc.any():
        return
    tree = _tree()
    plan = alleviate_oscillation(tree, _visits([1], {1: X[osc]}, {1: X[~osc]}))
    if not plan.changes:  # identical states, mostly not oscillating
        return
    (c,) = plan.changes
    slow = plan.tree.predict(X) == A["slow-rotate-left"]
    assert (plan.tree.predict(X[~slow]) == A["rotate-left"]).all()
    if c["how"] == "whole leaf":
        assert slow.all()
        return
    assert c["routed"]["slow"] == {"inside": int(slow[osc].sum()), "outside": int(slow[~osc].sum())}
    # The slow side holds the larger share of oscillating states.
    assert slow[osc].sum() / slow.sum() >= (~slow[osc]).sum() / max((~slow).sum(), 1)
    # Separable on a feature: every oscillating state goes slow, no other does.
    for f in (0, GOAL_BEARING):
        if X[osc, f].max() < X[~osc, f].min() or X[osc, f].min() > X[~osc, f].max():
            assert np.array_equal(slow, osc)
            break


def test_fix_oscillation_slows_the_dithering_leaves_and_reverifies():
    tree = _alternating_tree()
    only = fix_oscillation(
        tree, scenarios=["stage1"], episodes=1, detector="dither", repair_specs=False, max_steps=40
    )
    assert only.oscillation["flagged"] == [1, 2]
    assert only.tree.action.tolist() == [-1, A["slow-rotate-right"], A["slow-rotate-left"]]
    assert only.tree.provenance["parent"]["content_hash"] == tree.content_hash
    # The window-5 rule never flags pure alternation: nothing to fix.
    none = fix_oscillation(
        tree, scenarios=["stage1"], episodes=1, detector="window5", repair_specs=False, max_steps=40
    )
    assert none.oscillation["flagged"] == [] and none.changes == []
    # With the spec repairs: certified against every shipped spec, the slow leaves
    # changed only where a spec demanded it.
    full = fix_oscillation(tree, scenarios=["stage1"], episodes=1, detector="dither", max_steps=40)
    assert int(full.exit_code) == 0
    assert [c["spec"] for c in full.changes][:2] == ["oscillation", "oscillation"]
    assert {r.name for r in full.report.trees[0].results} >= {"collision", "freezing"}
    assert all(not r.violations for r in full.report.trees[0].results)


def test_cli_oscillation_certified(tmp_path):
    src, out = tmp_path / "alt.json", tmp_path / "out.json"
    _alternating_tree().save(src)
    code, stdout, err = run_cli(
        "fix", src, "--oscillation", "--scenario", "stage1", "--episodes", "1",
        "--detector", "dither", "--format", "json", "-o", out,
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["verdict"] == "certified" and doc["oscillation"]["flagged"] == [1, 2]
    fixed = TreePolicy.load(out)
    assert fixed.provenance["method"] == "oscillation-fix"
    assert fixed.provenance["oscillation"]["detector"] == "dither"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scenario", "stage1"], "--scenario needs --oscillation"),
        (["--whole-leaves"], "--whole-leaves needs --oscillation"),
        (["--z"], "--whole-leaves needs --oscillation"),  # the hidden old name of the option
        (["--oscillation"], "--oscillation needs a --scenario"),
        (["--oscillation", "--scenario", "heldout/utrap"], "a held-out world"),
        (["--oscillation", "--scenario", "heldout_plus"], "a held-out world"),
        (["--oscillation", "--scenario", "stage1", "--window", "4"], "too short"),
        (["--oscillation", "--scenario", "stage1", "--window", "3", "--detector", "dither"], "4"),
        (["--oscillation", "--scenario", "nowhere"], "nowhere"),
        (["--oscillation", "--scenario", "stage1", "--episodes", "0"], "at least 1"),
    ],
)
def test_cli_oscillation_bad_input_exits_2_with_one_line(tmp_path, args, message):
    out = tmp_path / "out.json"
    code, _, err = run_cli("fix", REPO / "trees/crowdnav/mviper.json", *args, "-o", out)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not out.exists()
