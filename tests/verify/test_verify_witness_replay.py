"""Witness replay: the engine's vectorised exact evaluation against the reference evaluator.

``_engine._holds`` (``lang.evaluate_batch``) evaluates a bound condition on many float32 states;
``lang.evaluate`` (exact Fractions, one state at a time) is the reference.
Conditions are random IR over crowdnav's real, int and grid features; states
are random domain states, and constants are often taken from the states
themselves (sums and products of their exact values, plus or minus one float32
ulp), so that comparisons sit exactly on or next to their boundary, where
float64 arithmetic alone would round the wrong way.
"""

from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from xain_verify import load_schema
from xain_verify.verify import _engine, lang

SCHEMA = load_schema("crowdnav")
REAL, INT = [0, 1], [2]
CELLS = list(range(3, 3 + 210))
OPS = ["<", "<=", "==", "!=", ">", ">="]


def states(rng: np.random.Generator, n: int) -> np.ndarray:
    X = np.zeros((n, SCHEMA.n_features), dtype=np.float32)
    X[:, 0] = rng.uniform(0, 20, n)
    X[:, 1] = rng.uniform(-np.pi, np.pi, n)
    X[:, 2] = rng.integers(0, 10, n)
    X[:, 3:] = rng.random((n, 210)) < 0.3
    # A few exact values shared between rows: equalities that hold exactly.
    X[::3, 0] = np.float32(0.1)
    X[::4, 1] = np.float32(-0.3)
    return X


@st.composite
def numbers(draw, depth=0):
    kind = draw(
        st.sampled_from(["var", "const", "add", "mul", "div", "abs"][: 2 if depth > 2 else 6])
    )
    if kind == "var":
        return lang.Var(draw(st.sampled_from(REAL + INT + CELLS[:5])))
    if kind == "const":
        return lang.Const(
            Fraction(draw(st.integers(-40, 40)), draw(st.sampled_from([1, 3, 10, 2**23])))
        )
    if kind == "add":
        return lang.Add(tuple(draw(st.lists(numbers(depth + 1), min_size=2, max_size=4))))
    if kind == "mul":
        return lang.Mul(draw(numbers(depth + 1)), draw(numbers(depth + 1)))
    if kind == "div":
        return lang.Div(draw(numbers(depth + 1)), Fraction(draw(st.sampled_from([3, 7, 10, -5]))))
    return lang.Abs(draw(numbers(depth + 1)))


@st.composite
def conditions(draw, depth=0):
    kind = draw(
        st.sampled_from(
            ["cmp", "cmp", "moving", "and", "or", "not", "const"][: 3 if depth > 1 else 7]
        )
    )
    if kind == "cmp":
        return lang.Cmp(draw(st.sampled_from(OPS)), draw(numbers()), draw(numbers()))
    if kind == "moving":
        chains = tuple(
            (3 + c, 73 + c, 143 + c)
            for c in draw(st.sets(st.integers(0, 69), min_size=1, max_size=6))
        )
        return lang.Cmp(
            draw(st.sampled_from(OPS)),
            lang.Moving(chains),
            lang.Const(Fraction(draw(st.integers(0, 8)))),
        )
    if kind in ("and", "or"):
        values = tuple(draw(st.lists(conditions(depth + 1), min_size=2, max_size=3)))
        return (lang.And if kind == "and" else lang.Or)(values)
    if kind == "not":
        return lang.Not(draw(conditions(depth + 1)))
    return lang.BoolConst(draw(st.booleans()))


def on_boundary(cond, X: np.ndarray, rng) -> lang.Cmp:
    """A comparison of a linear form with a constant that is the form's exact value on
    one row of ``X``, give or take a float32 ulp: the hardest case for float64."""
    row = X[int(rng.integers(0, X.shape[0]))]
    coef = [Fraction(int(rng.integers(-9, 10)), int(rng.choice([1, 3, 7]))) for _ in REAL]
    form = lang.Add(
        tuple(lang.Mul(lang.Const(c), lang.Var(i)) for c, i in zip(coef, REAL, strict=True))
    )
    exact = sum((c * Fraction(float(row[i])) for c, i in zip(coef, REAL, strict=True)), Fraction(0))
    shift = Fraction(int(rng.integers(-1, 2)), 2**24) * int(rng.integers(0, 2))
    return lang.And((cond, lang.Cmp(str(rng.choice(OPS)), form, lang.Const(exact + shift))))


@settings(max_examples=300, deadline=None)
@given(cond=conditions(), seed=st.integers(0, 2**32 - 1), boundary=st.booleans())
def test_vectorised_equals_reference_on_random_witnesses(cond, seed, boundary):
    rng = np.random.default_rng(seed)
    X = states(rng, 64)
    if boundary:
        cond = on_boundary(lang.BoolConst(True), X, rng)
    got = _engine._holds(cond, X)
    want = np.array([bool(lang.evaluate(cond, x)) for x in X])
    assert got.dtype == bool and got.shape == (X.shape[0],)
    assert np.array_equal(got, want), np.flatnonzero(got != want)


def test_boundary_cases_that_float64_gets_wrong():
    # 0.1f + 0.2f as exact rationals vs its float64 sum: decided exactly.
    X = np.zeros((2, SCHEMA.n_features), dtype=np.float32)
    X[:, 0], X[:, 1] = np.float32(0.1), np.float32(0.2)
    X[1, 1] = np.nextafter(np.float32(0.2), np.float32(1))
    exact = Fraction(float(np.float32(0.1))) + Fraction(float(np.float32(0.2)))
    for op in OPS:
        for c in (exact, exact + Fraction(1, 2**80), exact - Fraction(1, 2**80)):
            cond = lang.Cmp(op, lang.Add((lang.Var(0), lang.Var(1))), lang.Const(c))
            want = [bool(lang.evaluate(cond, x)) for x in X]
            assert _engine._holds(cond, X).tolist() == want, (op, c)
