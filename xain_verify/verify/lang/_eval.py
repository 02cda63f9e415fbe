"""Exact evaluation of a bound condition on states: the reference and the vectorised one.

A state's float32 values are read as the exact rationals they represent;
constants are exact rationals (``0.1`` is 1/10). :func:`evaluate` is the
reference, plain Python with :class:`~fractions.Fraction`, one state at a
time. :func:`evaluate_batch` gives the same answer for a whole batch with
numpy: every number is computed in float64 together with a rigorous bound on
its rounding error, a comparison is decided where the bound separates its two
sides, and only the rows it leaves open are evaluated again exactly with
:func:`evaluate` (equalities on the nose, for instance). The tests check that
both agree on random witnesses.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np

from ._ir import (
    Abs,
    Add,
    And,
    BoolConst,
    BoolExpr,
    Cmp,
    Const,
    Div,
    Expr,
    Moving,
    Mul,
    Not,
    NumExpr,
    Or,
    Var,
    unknown_node,
)

__all__ = ["evaluate", "evaluate_batch"]

_CMP = {
    "<": lambda a, b: a < b,
    "<=": lambda a, b: a <= b,
    "==": lambda a, b: a == b,
    "!=": lambda a, b: a != b,
    ">": lambda a, b: a > b,
    ">=": lambda a, b: a >= b,
}


def evaluate(ir: Expr, x) -> bool | Fraction:
    """Evaluate IR on one state exactly (float32 values read as exact rationals)."""
    # float32 -> float64 is exact; equality of floats is exact, so Moving compares floats.
    xs = np.asarray(x, dtype=np.float32).astype(np.float64).tolist()
    vals: dict[int, Fraction] = {}

    def num(i: int) -> Fraction:
        if i not in vals:
            vals[i] = Fraction(xs[i])
        return vals[i]

    def ev(n):
        match n:
            case Const(value):
                return value
            case Var(i):
                return num(i)
            case Add(terms):
                return sum((ev(s) for s in terms), Fraction(0))
            case Mul(a, b):
                return ev(a) * ev(b)
            case Div(a, d):
                return ev(a) / d
            case Abs(a):
                return abs(ev(a))
            case Moving(chains):
                return Fraction(
                    sum(xs[a] != xs[b] for chain in chains for a, b in itertools.pairwise(chain))
                )
            case Cmp(op, a, b):
                return _CMP[op](ev(a), ev(b))
            case And(values):
                return all(ev(v) for v in values)
            case Or(values):
                return any(ev(v) for v in values)
            case Not(a):
                return not ev(a)
            case BoolConst(value):
                return value
        raise unknown_node(n)

    return ev(ir)


# Unit roundoff of float64, and an absolute term for underflow (subnormal spacing).
_U = 2.0**-53
_TINY = 2.0**-1070


def evaluate_batch(ir: BoolExpr, X) -> np.ndarray:
    """The exact value of a condition on every row of ``X``, as a bool array.

    Parameters
    ----------
    ir : BoolExpr
        A bound condition.
    X : array-like of shape (n_states, n_features)
        States; cast to float32 (the values the tree sees), then read exactly.

    Returns
    -------
    ndarray of bool, shape (n_states,)
        Equal to ``[evaluate(ir, x) for x in X]``.
    """
    X32 = np.atleast_2d(np.asarray(X, dtype=np.float32))
    X64 = X32.astype(np.float64)
    n = X64.shape[0]

    def num(node: NumExpr) -> tuple[np.ndarray, np.ndarray]:
        """``(value, error)``: float64 values and a bound on their distance to the exact ones."""
        match node:
            case Const(value):
                try:
                    v = float(value)
                except OverflowError:  # beyond float64: every row is evaluated exactly
                    return np.zeros(n), np.full(n, np.inf)
                exact = Fraction(v) == value  # integers, 0.5, ...: no error at all
                err = 0.0 if exact else 2 * _U * abs(v) + _TINY
                return np.full(n, v), np.full(n, err)
            case Var(i):
                return X64[:, i], np.zeros(n)
            case Moving(chains):
                total = np.zeros(n)
                for chain in chains:
                    for a, b in itertools.pairwise(chain):
                        total += X64[:, a] != X64[:, b]
                return total, np.zeros(n)
            case Add(terms):
                v, e, mag = np.zeros(n), np.zeros(n), np.zeros(n)
                ints = np.ones(n, dtype=bool)
                for t in terms:
                    tv, te = num(t)
                    v = v + tv
                    e = e + te
                    mag = mag + np.abs(tv) + te
                    ints &= (te == 0) & (tv == np.round(tv))
                # Each addition rounds once, by at most u times a partial sum <= mag; sums
                # of exact integers below 2**53 (cell counts) do not round at all.
                return v, np.where(ints & (mag < 2.0**53), 0.0, e + 2 * len(terms) * _U * mag)
            case Mul(a, b):
                av, ae = num(a)
                bv, be = num(b)
                v = av * bv
                err = np.abs(av) * be + np.abs(bv) * ae + ae * be + 2 * _U * np.abs(v) + _TINY
                exact = (ae == 0) & (be == 0) & (v == np.round(v)) & (np.abs(v) < 2.0**53)
                exact &= (av == np.round(av)) & (bv == np.round(bv))
                return v, np.where(exact, 0.0, err)
            case Div(a, d):
                av, ae = num(a)
                try:
                    df = float(d)
                except OverflowError:
                    return np.zeros(n), np.full(n, np.inf)
                v = av / df
                return v, ae / abs(df) * (1 + 4 * _U) + 4 * _U * np.abs(v) + _TINY
            case Abs(a):
                av, ae = num(a)
                return np.abs(av), ae
        raise unknown_node(node)

    def cond(node: BoolExpr) -> np.ndarray:
        match node:
            case BoolConst(value):
                return np.full(n, value)
            case Not(a):
                return ~cond(a)
            case And(values):
                return (
                    np.logical_and.reduce([cond(v) for v in values]) if values else np.ones(n, bool)
                )
            case Or(values):
                return (
                    np.logical_or.reduce([cond(v) for v in values]) if values else np.zeros(n, bool)
                )
            case Cmp(op, a, b):
                av, ae = num(a)
                bv, be = num(b)
                with np.errstate(invalid="ignore", over="ignore"):
                    diff = av - bv
                    err = ae + be + 2 * _U * np.abs(diff)
                    out = _CMP[op](diff, 0.0)
                    # The float64 sign of a - b is the exact one where the error bound
                    # separates it from 0 (or both sides are exact); elsewhere, exactly.
                    sure = (
                        np.isfinite(diff) & np.isfinite(err) & ((np.abs(diff) > err) | (err == 0))
                    )
                for r in np.flatnonzero(~sure).tolist():
                    out[r] = evaluate(node, X32[r])
                return out
        raise unknown_node(node)

    return cond(ir).astype(bool)
