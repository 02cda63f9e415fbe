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
witness must reach the named leaf and satisfy both specs' conditions. A
violating state that no rule's guard covers must end in exit 1 ("uncovered",
with such a state as witness).

The conflict test draws up to three specs whose forbidden sets can cover every
action and compares :func:`fix` with a brute-force search for *conflict
states* (every action forbidden by some spec that holds there): a reported
conflict is always one (at the witness, with the listed forbidders), a
certified output means there is none anywhere, and a conflict state inside a
violating region is never certified.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st
from support import ACTIONS, CONDITIONS, SCHEMA, STATES, np_eval, trees
from support import repair_specs as specs
from support import write_repair_spec as _write

from xain_verify.exceptions import ExitCode
from xain_verify.repair import fix
from xain_verify.verify import check
from xain_verify.verify.engine import bind_repair

_SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _check_fixed(tree, drawn, tmp_path, *, split_moving=False, max_growth=None):
    spec_objs = [_write(tmp_path, k, *s) for k, s in enumerate(drawn)]
    bound = [s.bind(SCHEMA) for s in spec_objs]
    before = check([tree], spec_objs).trees[0]
    # A vacuous spec (no state satisfies its condition) certifies nothing: fix refuses it.
    assume(all(r.non_vacuous is not False for r in before.results))
    flagged = {leaf for r in before.results for leaf in r.violating_leaves}
    result = fix(tree, spec_objs, split_moving=split_moving, max_growth=max_growth)
    if max_growth is not None and result.conflict is not None:
        if result.conflict.kind == "too large":
            return result
    if max_growth is not None and result.exit_code == ExitCode.OK:
        assert result.tree.node_count <= max_growth * tree.node_count
    if len(drawn) == 1 and result.rounds == 1:
        # A violating state no guard covers is exit 1 with such a state (never a rule used
        # where its guard is false).
        (s0,), (b0,) = spec_objs, bound
        rules0 = bind_repair(s0, SCHEMA)
        old_action0 = tree.predict(STATES)
        violating0 = np_eval(b0.condition, STATES) & np.isin(old_action0, sorted(b0.forbidden))
        covered = np.logical_or.reduce([np_eval(r.guard, STATES) for r in rules0])
        if (violating0 & ~covered).any():
            assert result.exit_code == ExitCode.VIOLATED
            assert result.conflict is not None and result.conflict.kind == "uncovered"
            x = result.conflict.witness.astype(np.float32)[None]
            assert np_eval(b0.condition, x)[0]
            assert not any(np_eval(r.guard, x)[0] for r in rules0)
            return result
    if result.exit_code == ExitCode.VIOLATED:
        c = result.conflict
        assert c is not None
        if c.kind in ("conflict", "uncovered"):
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
            loose = any("guards decided" in a for a in rec["decided_over_box"])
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


# Known bug (closing note of 2026-12-25, issue 19): some drawn trees break a guarantee
# under max_growth (derandomized draws find one every time). Not strict: random draws
# often pass; the bug stays open until this marker can go.
@pytest.mark.xfail(reason="max_growth coarse patches: a known repair bug (issue 19)", strict=False)
@settings(max_examples=15, **_SETTINGS)
@given(tree=trees(), drawn=specs(n_max=2))
def test_fix_max_growth_against_enumeration(tmp_path, tree, drawn):
    # Coarse and whole-leaf patches: still every spec, unflagged leaves unchanged, rules kept.
    _check_fixed(tree, drawn, tmp_path, max_growth=1.3)


@pytest.mark.slow
@settings(max_examples=300, **_SETTINGS)
@given(tree=trees(), drawn=specs(n_max=2), split_moving=st.booleans())
def test_fix_against_enumeration_long(tmp_path, tree, drawn, split_moving):
    _check_fixed(tree, drawn, tmp_path, split_moving=split_moving)


@st.composite
def covering_specs(draw):
    """Two or three specs, one forbidding stop and one every other action, so that
    their conditions overlapping is a conflict; a third at random."""
    out = []
    for forbidden in ("{stop}", "actions - {stop}"):
        condition = draw(CONDITIONS)
        rules = [(draw(CONDITIONS), draw(st.sets(st.integers(0, 3), min_size=1)))]
        out.append((condition, forbidden, rules, True))
    if draw(st.booleans()):
        out.append(draw(specs(n_max=1))[0])
    return out


def _conflict_states(bound) -> np.ndarray:
    every = set(range(len(ACTIONS)))
    holds = np.array([np_eval(b.condition, STATES) for b in bound])
    # Per state: the union of the forbidden sets of the specs that hold there.
    mask = np.zeros((STATES.shape[0], len(ACTIONS)), dtype=bool)
    for b, h in zip(bound, holds, strict=True):
        mask[np.ix_(h, sorted(b.forbidden))] = True
    assert len(every) == mask.shape[1]
    return mask.all(1)


@settings(max_examples=30, **_SETTINGS)
@given(tree=trees(), drawn=covering_specs())
def test_conflicts_are_proven_against_brute_force(tmp_path, tree, drawn):
    spec_objs = [_write(tmp_path, k, *s) for k, s in enumerate(drawn)]
    bound = [s.bind(SCHEMA) for s in spec_objs]
    before = check([tree], spec_objs).trees[0]
    assume(all(r.non_vacuous is not False for r in before.results))
    result = fix(tree, spec_objs)
    event(f"exit {int(result.exit_code)}, {getattr(result.conflict, 'kind', 'no conflict')}")
    conflict_states = _conflict_states(bound)
    old_action = tree.predict(STATES)
    violating = np.zeros(STATES.shape[0], dtype=bool)
    for b in bound:
        violating |= np_eval(b.condition, STATES) & np.isin(old_action, sorted(b.forbidden))
    if result.exit_code == ExitCode.OK:
        assert not conflict_states.any()
        return
    if conflict_states[violating].any():
        assert result.exit_code == ExitCode.VIOLATED
    c = result.conflict
    if c is not None and c.kind == "conflict":
        x = c.witness.astype(np.float32)[None]
        row = np.flatnonzero((STATES == x).all(1))
        assert row.size == 1 and conflict_states[row[0]]
        names = [s.name for s in spec_objs]
        for action, forbidders in c.forbidders.items():
            a = ACTIONS.index(action)
            assert forbidders, action
            for name in forbidders:
                b = bound[names.index(name)]
                assert a in b.forbidden and np_eval(b.condition, x)[0]
