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

import itertools
from decimal import Decimal, getcontext
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xain_verify import TreePolicy, load_schema
from xain_verify.verify import check, load_spec
from xain_verify.verify import lang as E

SCHEMA_PATH = Path(__file__).with_name("data") / "verify_tiny.toml"
SCHEMA = load_schema(SCHEMA_PATH)
ULP = 2.0**-23
N_F = SCHEMA.n_features
getcontext().prec = 60


def _all_states() -> np.ndarray:
    g = SCHEMA.grid
    cells = ((np.arange(2**g.size)[:, None] >> np.arange(g.size)) & 1).astype(np.float64)
    modes = np.arange(3, dtype=np.float64)
    rs = 1.0 + ULP * np.arange(9)
    m, r, c = np.meshgrid(modes, rs, np.arange(cells.shape[0]), indexing="ij")
    X = np.zeros((m.size, N_F))
    X[:, 0] = m.ravel()
    X[:, 1] = r.ravel()
    X[:, 2:] = cells[c.ravel()]
    return X.astype(np.float32)


STATES = _all_states()


def exact(q: float | Fraction) -> str:
    """The exact decimal of a dyadic rational (so the spec reads the same number)."""
    q = Fraction(q)
    d = Decimal(q.numerator) / Decimal(q.denominator)
    assert Fraction(d) == q
    s = format(d, "f")
    return s if "." in s else s + ".0"


# ----------------------------------------------------------------------------- brute force


def np_eval(ir, X):
    """Vectorised float64 evaluation (exact here: dyadic constants with few bits)."""
    n = X.shape[0]
    match ir:
        case E.Const(value):
            return np.full(n, float(value))
        case E.Var(i):
            return X[:, i].astype(np.float64)
        case E.Add(terms):
            return sum((np_eval(t, X) for t in terms), np.zeros(n))
        case E.Mul(a, b):
            return np_eval(a, X) * np_eval(b, X)
        case E.Div(a, d):
            return np_eval(a, X) / float(d)
        case E.Abs(a):
            return np.abs(np_eval(a, X))
        case E.Moving(chains):
            out = np.zeros(n)
            for chain in chains:
                for a, b in itertools.pairwise(chain):
                    out += X[:, a] != X[:, b]
            return out
        case E.Cmp(op, a, b):
            a, b = np_eval(a, X), np_eval(b, X)
            return {"<": a < b, "<=": a <= b, "==": a == b, "!=": a != b, ">": a > b, ">=": a >= b}[
                op
            ]
        case E.And(values):
            return np.logical_and.reduce([np_eval(v, X) for v in values])
        case E.Or(values):
            return np.logical_or.reduce([np_eval(v, X) for v in values])
        case E.Not(a):
            return ~np_eval(a, X)
        case E.BoolConst(value):
            return np.full(n, value)
    raise TypeError(ir)


def brute_force(tree, bound) -> list[int]:
    cond = np_eval(bound.condition, STATES)
    leaves = tree.apply(STATES)
    bad = cond & np.isin(tree.action[leaves], sorted(bound.forbidden))
    return sorted(set(leaves[bad].tolist()))


# ----------------------------------------------------------------------------- strategies

# Beyond the float32 range: float32(t) overflows to +-inf, one side is unreachable.
HUGE_T = [-1e39, 1e39, -3.5e38, 3.5e38]
BINARY_T = [-0.5, 0.0, 0.5, 1.0, 1.0 - 2**-30, 1.5, 2.0**-40, *HUGE_T]
MODE_T = [-1.0, 0.0, 0.5, 1.0, 1.0 - 2**-30, 1.5, 2.0, 1.0 + 2**-30, *HUGE_T]
# On float32 values, halfway between two, and just below one (float32(t) > t).
REAL_T = (
    [1.0 + k * ULP for k in range(-1, 10)]
    + [1.0 + (k + 0.5) * ULP for k in range(-1, 9)]
    + [1.0 + k * ULP - 2**-40 for k in range(0, 9)]
    + HUGE_T
)


@st.composite
def trees(draw):
    left, right, feature, threshold, action = [], [], [], [], []

    def node(depth):
        i = len(left)
        left.append(-1)
        right.append(-1)
        if depth >= 5 or draw(st.integers(0, 9)) < 2 + depth:
            feature.append(-1)
            threshold.append(0.0)
            action.append(draw(st.integers(0, SCHEMA.n_actions - 1)))
            return i
        f = draw(st.integers(0, N_F - 1))
        pool = MODE_T if f == 0 else REAL_T if f == 1 else BINARY_T
        feature.append(f)
        threshold.append(draw(st.sampled_from(pool)))
        action.append(-1)
        left[i] = node(depth + 1)
        right[i] = node(depth + 1)
        return i

    node(0)
    return TreePolicy(
        schema=SCHEMA, left=left, right=right, feature=feature, threshold=threshold, action=action
    )


OPS = st.sampled_from(["<", "<=", "==", "!=", ">", ">="])
FRAME = st.sampled_from(["t", "t-1", "t-2", ":"])
IDX = st.sampled_from(["0", "1", "0..1", ":"])
REAL_C = st.integers(-4, 20).map(lambda j: exact(1 + j * 2**-24))
SMALL_C = st.integers(0, 20).map(lambda j: exact(j * 2**-24))


def _cells(frame, r, c):
    return f"occ[{frame}][{r}][{c}]"


ATOMS = st.one_of(
    st.builds(lambda op, k: f"moving_cells {op} {k}", OPS, st.integers(0, 6)),
    st.builds(
        lambda r, c, op, k: f"moving({_cells(':', r, c)}) {op} {k}",
        IDX,
        IDX,
        OPS,
        st.integers(0, 3),
    ),
    st.builds(
        lambda f, r, c, op, k: f"count({_cells(f, r, c)}) {op} {k}",
        FRAME,
        IDX,
        IDX,
        OPS,
        st.integers(0, 4),
    ),
    st.builds(
        lambda fn, f, r, c: f"{fn}({_cells(f, r, c)})",
        st.sampled_from(["any", "all", "none"]),
        FRAME,
        IDX,
        IDX,
    ),
    st.builds(
        lambda f, r, c, b: f"{_cells(f, r, c)} == {b}",
        st.sampled_from(["t", "t-1", "t-2"]),
        st.sampled_from("01"),
        st.sampled_from("01"),
        st.sampled_from("01"),
    ),
    st.builds(lambda op, k: f"mode {op} {k}", OPS, st.sampled_from(["0", "1", "2", "0.5", "3"])),
    st.just("mode in {stop, forward}"),
    st.builds(lambda op, c: f"r {op} {c}", OPS, REAL_C),
    st.builds(lambda c, op, d: f"abs(r - {c}) {op} {d}", REAL_C, OPS, SMALL_C),
    # Relational: left to z3 by the intervals.
    st.builds(
        lambda a, op, c: f"{a} * r + mode {op} {c}", st.sampled_from(["1", "2", "-1"]), OPS, REAL_C
    ),
    st.builds(lambda op, c: f"r + count(occ[t][0][:]) {op} {c}", OPS, REAL_C),
    # float32 lattice: r + r is a multiple of 2**-23 (an odd multiple of 2**-24 is UNSAT).
    st.builds(lambda op, c: f"r + 2 * r - moving_cells {op} {c}", OPS, REAL_C),
    st.builds(lambda op, c: f"3 * r - mode {op} {c}", OPS, SMALL_C),
    # Products: left to z3 and its float32 portfolio.
    st.builds(lambda op, c: f"r * mode {op} {c}", OPS, REAL_C),
    # Constants beyond the float32 range.
    st.builds(lambda op, c: f"r {op} {c}", OPS, st.sampled_from(["1e39", "-1e39", "3.5e38"])),
    # Integer-linear with unit coefficients of both signs (every total in range is reached).
    st.builds(
        lambda f, op, k: f"count(occ[{f}][:][0]) - count(occ[t-1][:][1]) + mode {op} {k}",
        st.sampled_from(["t", "t-2"]),
        OPS,
        st.integers(-2, 4),
    ),
    # Integer-linear with a non-unit coefficient.
    st.builds(
        lambda op, k: f"2 * mode - count(occ[t][:][0]) + occ[t-1][1][1] {op} {k}",
        OPS,
        st.integers(-2, 4),
    ),
)

CONDITIONS = st.recursive(
    ATOMS,
    lambda inner: st.one_of(
        st.builds(lambda a, b: f"({a}) and ({b})", inner, inner),
        st.builds(lambda a, b: f"({a}) or ({b})", inner, inner),
        st.builds(lambda a: f"not ({a})", inner),
    ),
    max_leaves=5,
)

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
