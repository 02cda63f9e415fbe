"""Repair against enumeration: random trees and specs over the tiny schema, every state checked.

Schema ``tests/data/verify_tiny.toml`` (110592 states, all enumerated). For
each hypothesis example: a random tree, one or two random specs with random
``[repair]`` rules, then :func:`xain_verify.repair.fix`, and by brute force
over every state of the domain:

* every spec holds on the fixed tree;
* every state whose original leaf no spec flagged keeps its action;
* every originally violating state gets an action its spec's rules allow:
  the action set of the first rule whose guard holds there, or, where the
  change record says a guard was decided over the box, one of the rules'
  actions.

With two specs a repair may instead stop with exit 1 on a conflict: then the
witness must reach the named leaf and satisfy both specs' conditions.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from support import SCHEMA, STATES, np_eval, trees
from support import repair_specs as specs
from support import write_repair_spec as _write

from xain_verify.exceptions import ExitCode
from xain_verify.repair import fix
from xain_verify.verify import check
from xain_verify.verify.engine import bind_repair

_SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _check_fixed(tree, drawn, tmp_path, *, split_moving=False):
    spec_objs = [_write(tmp_path, k, *s) for k, s in enumerate(drawn)]
    bound = [s.bind(SCHEMA) for s in spec_objs]
    before = check([tree], spec_objs).trees[0]
    # A vacuous spec (no state satisfies its condition) certifies nothing: fix refuses it.
    assume(all(r.non_vacuous is not False for r in before.results))
    flagged = {leaf for r in before.results for leaf in r.violating_leaves}
    result = fix(tree, spec_objs, split_moving=split_moving)
    if result.exit_code == ExitCode.VIOLATED:
        c = result.conflict
        assert (c is not None and len(drawn) == 2) or result.rounds > 1
        if c is not None:
            x = c.witness.astype(np.float32)[None]
            assert result.tree.apply(x)[0] == c.leaf
            for name in c.specs:
                b = bound[[s.name for s in spec_objs].index(name)]
                assert np_eval(b.condition, x)[0]
        return result
    assert result.exit_code == ExitCode.OK, result.exit_code
    new = result.tree
    old_leaf = tree.apply(STATES)
    old_action = tree.action[old_leaf]
    new_action = new.predict(STATES)
    # 1. Every spec holds, by enumeration.
    for b in bound:
        cond = np_eval(b.condition, STATES)
        assert not (cond & np.isin(new_action, sorted(b.forbidden))).any(), b.name
    # 2. Unflagged leaves keep their actions, state by state.
    keep = ~np.isin(old_leaf, sorted(flagged))
    assert np.array_equal(new_action[keep], old_action[keep])
    # 3. Violating states get an action the rules allow.
    changes = {c["leaf"]: c for c in result.changes}
    for s, b in zip(spec_objs, bound, strict=True):
        rules = bind_repair(s, SCHEMA)
        violating = np_eval(b.condition, STATES) & np.isin(old_action, sorted(b.forbidden))
        if len(bound) > 1:
            # Other specs' rules may have had the last word on shared states.
            allowed_any = set().union(
                *(r.actions for o in spec_objs for r in bind_repair(o, SCHEMA))
            )
            assert np.isin(new_action[violating], sorted(allowed_any)).all()
            continue
        guards = np.array([np_eval(r.guard, STATES) for r in rules])
        first = np.where(guards.any(0), guards.argmax(0), -1)
        for i in np.flatnonzero(violating):
            rec = changes[int(old_leaf[i])]
            loose = any(not a.startswith("condition") for a in rec["decided_over_box"])
            if loose or first[i] < 0:
                ok = set().union(*(r.actions for r in rules))
            else:
                ok = set(rules[first[i]].actions)
            assert int(new_action[i]) in ok, (i, rec)
    assert result.rounds <= 2 or len(bound) > 1
    return result


@settings(max_examples=25, **_SETTINGS)
@given(tree=trees(), drawn=specs(n_max=1))
def test_fix_one_spec_against_enumeration(tmp_path, tree, drawn):
    _check_fixed(tree, drawn, tmp_path)


@settings(max_examples=15, **_SETTINGS)
@given(tree=trees(), drawn=specs(n_max=2))
def test_fix_two_specs_against_enumeration(tmp_path, tree, drawn):
    _check_fixed(tree, drawn, tmp_path)


@settings(max_examples=15, **_SETTINGS)
@given(tree=trees(), drawn=specs(n_max=2))
def test_fix_split_moving_against_enumeration(tmp_path, tree, drawn):
    # Stillness split on the known obstacles' frames: the same three guarantees.
    _check_fixed(tree, drawn, tmp_path, split_moving=True)


@pytest.mark.slow
@settings(max_examples=300, **_SETTINGS)
@given(tree=trees(), drawn=specs(n_max=2), split_moving=st.booleans())
def test_fix_against_enumeration_long(tmp_path, tree, drawn, split_moving):
    _check_fixed(tree, drawn, tmp_path, split_moving=split_moving)
