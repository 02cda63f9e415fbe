"""Repair's incremental re-check: what it inherits, and that it agrees with a fresh check.

After each edit ``fix`` asks the engine again about every (leaf, spec) pair
except those the last check proved (a leaf with its origin's action inside a
leaf that spec certified). These tests pin which pairs are inherited, that
the counts still add up to every leaf, and that the verdicts and violating
leaves equal those of a from-scratch ``check`` of the same tree.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from support import REPO, trees
from support import repair_specs as specs
from support import write_repair_spec as _write

from xain_verify import TreePolicy
from xain_verify.model import Change, Split, edit
from xain_verify.model import node_origins as origins
from xain_verify.repair import fix
from xain_verify.repair._fix import _proven
from xain_verify.verify import check, default_specs

HANDBUILT = REPO / "trees/examples/handbuilt.json"
MVIPER = REPO / "trees/crowdnav/mviper.json"
COUNTS = ("inherited", "unreachable", "allowed", "by_intervals", "z3_queries")


def _violations(report):
    return [sorted(v.leaf for v in r.violations) for r in report.trees[0].results]


def test_origins_map_new_nodes_to_the_replaced_leaf():
    tree = TreePolicy.load(HANDBUILT)
    leaf = int(tree.leaves[0])
    sub = Split(0, 2.0, 1, Split(1, 0.5, 2, 3))
    new = edit(tree, [Change(leaf, sub)], method="test")
    got = origins(new, tree.node_count)
    assert np.array_equal(got[: tree.node_count], np.arange(tree.node_count))
    assert (got[tree.node_count :] == leaf).all()
    assert new.node_count == tree.node_count + 4


def test_only_pairs_the_last_check_proved_are_inherited():
    tree = TreePolicy.load(HANDBUILT)
    specs_ = default_specs("crowdnav")
    tr = check(tree, specs_).trees[0]
    names = [r.name for r in tr.results]
    (flagged,) = tr.results[names.index("freezing")].violating_leaves
    stop = tree.schema.action_index("stop")
    left = tree.schema.action_index("rotate-left")
    assert tree.action[flagged] == stop
    # The freezing leaf keeps `stop` on one side and rotates on the other.
    new = edit(tree, [Change(flagged, Split(0, 1.0, stop, left))], method="test")
    proven = _proven(tree, new, origins(new, tree.node_count), tr)
    kept, rotated = tree.node_count, tree.node_count + 1
    assert new.action[kept] == stop and new.action[rotated] == left
    for name, mask in zip(names, proven, strict=True):
        # Untouched leaves inherit wherever the spec did not flag them.
        untouched = [int(leaf) for leaf in tree.leaves if leaf != flagged]
        flagged_here = set(tr.results[names.index(name)].violating_leaves)
        assert all(mask[leaf] == (leaf not in flagged_here) for leaf in untouched), name
        # A new action is never inherited; the old action only where the spec had
        # certified the replaced leaf (not for freezing, which flagged it).
        assert not mask[rotated], name
        assert mask[kept] == (name != "freezing"), name
        assert not mask[~new.is_leaf].any()


def test_shipped_repair_inherits_and_agrees_with_a_fresh_check():
    result = fix(TreePolicy.load(MVIPER))
    assert result.exit_code == 0 and result.rounds >= 2
    final = result.report.trees[0]
    assert sum(r.inherited for r in final.results) > 0
    for r in final.results:
        # Every leaf is answered exactly one way.
        assert sum(getattr(r, k) for k in COUNTS) == final.leaves, r.name
    fresh = check(result.tree)
    assert fresh.exit_code == 0
    assert all(r.inherited == 0 for r in fresh.trees[0].results)
    assert result.report.trees[0].content_hash == result.tree.content_hash


def test_a_conflict_report_lists_what_a_fresh_check_finds(tmp_path):
    # Two specs that contradict on still scenes: fix stops with exit 1, and its report
    # (made by the incremental re-check) names the same violating leaves as `check`.
    a = tmp_path / "a.toml"
    a.write_text(
        'name = "a"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'condition = "moving_cells < 1"\nforbidden = "tagged(stop)"\n\n[repair]\n\n'
        '[[repair.rules]]\naction = "rotate-left"\n'
    )
    b = tmp_path / "b.toml"
    b.write_text(
        'name = "b"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'condition = "moving_cells < 1"\nforbidden = "actions - tagged(stop)"\n\n'
        '[repair]\n\n[[repair.rules]]\naction = "stop"\n'
    )
    result = fix(TreePolicy.load(HANDBUILT), [a, b])
    assert result.exit_code == 1 and result.conflict is not None
    assert _violations(result.report) == _violations(check(result.tree, [a, b]))


def test_proven_masks_are_validated():
    tree = TreePolicy.load(HANDBUILT)
    specs_ = default_specs("crowdnav")
    with pytest.raises(ValueError, match="entries"):
        check(tree, specs_, proven=[[None]])
    bad = [np.zeros(tree.node_count + 1, dtype=bool)] + [None] * (len(specs_) - 1)
    with pytest.raises(ValueError, match="shape"):
        check(tree, specs_, proven=[bad])
    # All-False masks change nothing.
    none = [np.zeros(tree.node_count, dtype=bool) for _ in specs_]
    assert _violations(check(tree, specs_, proven=[none])) == _violations(check(tree, specs_))


@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(tree=trees(), drawn=specs(n_max=2))
def test_every_round_agrees_with_a_fresh_check(tmp_path, tree, drawn):
    # Whatever the outcome (certified, conflict, no fixed point), the returned report is
    # the one a full check of the returned tree gives.
    spec_objs = [_write(tmp_path, k, *s) for k, s in enumerate(drawn)]
    if any(r.non_vacuous is False for r in check([tree], spec_objs).trees[0].results):
        return  # fix refuses vacuous specs
    result = fix(tree, spec_objs, max_rounds=2)
    fresh = check([result.tree], spec_objs)
    assert result.report.verdict == fresh.verdict
    assert _violations(result.report) == _violations(fresh)
