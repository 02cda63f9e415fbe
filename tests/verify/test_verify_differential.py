"""Differential soundness: the engine against enumeration of every state.

Schema ``tests/data/verify_tiny.toml``: ``mode`` in 0..2, a real ``r`` whose
domain holds exactly 9 float32 values (1 + k * 2**-23), and a 2x2 grid over
three frames: 3 * 9 * 4096 = 110592 states, all enumerated. Trees and spec
conditions are random (hypothesis); thresholds sit on, between and just below
float32 values. For every example, the set of violating leaves found by the
engine (intervals + z3, and z3 alone) equals the set found by brute force,
and nothing is left undecided.

The brute-force evaluator is vectorised float64 numpy, independent of the
engine's interval, z3 and Fraction code; it is exact here because every
constant is a dyadic rational written out as its exact decimal.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import CONDITIONS, SCHEMA, ULP, brute_force, exact, np_eval, trees

from xain_verify import TreePolicy
from xain_verify.verify import check, load_spec

FORBIDDEN = st.sampled_from(
    ["{stop}", "tagged(forward)", "actions - {stop}", "{rotate-left, stop}", "actions"]
)


def _spec(tmp_path, condition, forbidden):
    p = tmp_path / "random.toml"
    p.write_text(
        'name = "random"\ndescription = "d"\nschemas = ["verify-tiny"]\n'
        f"condition = '{condition}'\nforbidden = '{forbidden}'\n"
    )
    return load_spec(p)


def _agree(tmp_path, tree, condition, forbidden):
    spec = _spec(tmp_path, condition, forbidden)
    bound = spec.bind(SCHEMA)
    expected = brute_force(tree, bound)
    for solver_only in (False, True):
        r = check([tree], [spec], solver_only=solver_only).trees[0].results[0]
        assert not r.undecided, (solver_only, [u.reason for u in r.undecided])
        assert r.violating_leaves == expected, (solver_only, condition, forbidden)
        assert r.verdict == ("violated" if expected else "certified")
        for v in r.violations:  # already replayed by the engine; checked again here
            x = np.array(v.witness, dtype=np.float32)
            assert tree.apply(x[None])[0] == v.leaf
            assert np_eval(bound.condition, x[None])[0]


_SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@settings(max_examples=200, **_SETTINGS)
@given(tree=trees(), condition=CONDITIONS, forbidden=FORBIDDEN)
def test_engine_equals_enumeration(tmp_path, tree, condition, forbidden):
    _agree(tmp_path, tree, condition, forbidden)


@pytest.mark.slow
@settings(max_examples=1500, **_SETTINGS)
@given(tree=trees(), condition=CONDITIONS, forbidden=FORBIDDEN)
def test_engine_equals_enumeration_long(tmp_path, tree, condition, forbidden):
    _agree(tmp_path, tree, condition, forbidden)


@pytest.mark.parametrize(
    ("threshold", "condition", "violating"),
    [
        # t just below 1 + 2 ulp: float32(t) rounds up, but x <= t admits only k <= 1.
        (1 + 2 * ULP - 2**-40, f"r == {exact(1 + 2 * ULP)}", [2]),
        (1 + 2 * ULP - 2**-40, f"r <= {exact(1 + ULP)}", [1]),
        # t exactly on a float32 value: it goes left.
        (1 + 2 * ULP, f"r == {exact(1 + 2 * ULP)}", [1]),
        # Halfway between two float32 values.
        (1 + 2.5 * ULP, f"r >= {exact(1 + 2 * ULP)} and r <= {exact(1 + 3 * ULP)}", [1, 2]),
        # A real equality with no float32 solution: certified.
        (1 + 2.5 * ULP, f"r == {exact(1 + 2.5 * ULP)}", []),
        (1 + 2.5 * ULP, f"2 * r + mode == {exact(2 + 5 * ULP)}", []),
    ],
)
def test_thresholds_on_float32_boundaries(tmp_path, threshold, condition, violating):
    tree = TreePolicy(
        schema=SCHEMA,
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[1, -1, -1],
        threshold=[threshold, 0, 0],
        action=[-1, 1, 1],
    )
    spec = _spec(tmp_path, condition, "{stop}")
    assert brute_force(tree, spec.bind(SCHEMA)) == violating
    for solver_only in (False, True):
        r = check([tree], [spec], solver_only=solver_only).trees[0].results[0]
        assert r.violating_leaves == violating and not r.undecided


@pytest.mark.parametrize("count", [0, 1, 2])
def test_moving_counts_with_gaps(tmp_path, count):
    # Position (0, 0) with t and t-2 fixed equal and t-1 free changes 0 or 2 times, never 1:
    # its achievable counts have a gap that min/max reasoning alone would miss.
    t, t2 = SCHEMA.grid.index(0, 0, 0), SCHEMA.grid.index(2, 0, 0)
    tree = TreePolicy(
        schema=SCHEMA,
        left=[1, 2, -1, -1, -1],
        right=[4, 3, -1, -1, -1],
        feature=[t, t2, -1, -1, -1],
        threshold=[0.5, 0.5, 0, 0, 0],
        action=[-1, -1, 1, 1, 1],
    )
    spec = _spec(tmp_path, f"moving(occ[:][0][0]) == {count} and mode == 1", "{stop}")
    expected = brute_force(tree, spec.bind(SCHEMA))
    assert expected == {0: [2, 4], 1: [3, 4], 2: [2, 4]}[count]
    r = check([tree], [spec]).trees[0].results[0]
    assert r.violating_leaves == expected and r.z3_queries == 0 and not r.undecided


@pytest.mark.parametrize(
    "condition",
    [
        # Found by hypothesis: forcing `any(...)` to its maximum once re-opened a box
        # that a bound (`occ < 0`) had already emptied.
        "(any(occ[:][0][0])) and (not (occ[t][0][0] == 0))",
        "(count(occ[:][:][:]) >= 12) and (moving_cells == 0) and (mode != 1)",
        "(none(occ[t][:][:])) or (moving(occ[:][0][0]) == 1 and r > 1.0000001)",
    ],
)
def test_regressions(tmp_path, condition):
    tree = TreePolicy(schema=SCHEMA, left=[-1], right=[-1], feature=[-1], threshold=[0], action=[0])
    _agree(tmp_path, tree, condition, "tagged(forward)")


def test_condition_too_large_for_dnf_goes_to_z3(tmp_path):
    from xain_verify.verify._intervals import MAX_DISJUNCTS, Program

    pairs = [
        f"occ[{a}][{r}][{c}] != occ[{b}][{r}][{c}]"
        for a, b in (("t", "t-1"), ("t-1", "t-2"))
        for r in "01"
        for c in "01"
    ]
    condition = " and ".join([*pairs, "mode != 1"])  # 2**9 disjuncts after expansion
    assert 2**9 > MAX_DISJUNCTS
    spec = _spec(tmp_path, condition, "{stop}")
    assert not Program(spec.bind(SCHEMA).condition, SCHEMA).decidable
    t = SCHEMA.grid.index(1, 0, 0)
    tree = TreePolicy(
        schema=SCHEMA,
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[t, -1, -1],
        threshold=[0.5, 0, 0],
        action=[-1, 1, 0],
    )
    _agree(tmp_path, tree, condition, "{stop}")
    r = check([tree], [spec]).trees[0].results[0]
    assert r.violating_leaves == [1] and r.z3_queries == 1
