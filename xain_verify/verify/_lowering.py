"""Lowering a bound condition to atoms for interval reasoning.

The condition is put in negation normal form (:func:`nnf`) and expanded into
a disjunction of conjunctions (:func:`dnf`, capped at :data:`MAX_DISJUNCTS`);
each literal becomes one atom (:func:`literal`), one dataclass per kind:

:class:`BoundAtom`
    ``c*x + k op 0`` over one feature: folded into the box exactly (float32
    rounding inward for real features, integer rounding for integral ones).
:class:`LinearAtom`
    ``a <= sum(c_i * x_i) <= b`` over integral features, integer ``c_i``.
:class:`MovingAtom`
    ``a <= moving(P) <= b``: the number of changes between consecutive frames
    over the grid positions ``P``.
:class:`MixedAtom`
    ``sum(c_i * x_i) + sum(c_j * moving_j) op bound`` with real features or
    several moving terms, exact rational coefficients.
:class:`OpaqueAtom`
    anything else (products, nested ``abs``, huge coefficients): the
    conjunction is left to z3 unless another atom already refutes it.
:class:`ConstAtom`
    a literal that is constantly true or false.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from .. import _float32
from . import lang

__all__ = [
    "MAX_DISJUNCTS",
    "Atom",
    "BoundAtom",
    "ConstAtom",
    "LinearAtom",
    "MixedAtom",
    "MovingAtom",
    "OpaqueAtom",
    "TooManyDisjuncts",
    "dnf",
    "literal",
    "nnf",
]

#: Beyond this many disjuncts the condition is left to z3 as a whole.
MAX_DISJUNCTS = 256

_NEGATE = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}


class TooManyDisjuncts(Exception):
    """The condition expands to more than :data:`MAX_DISJUNCTS` disjuncts."""


def _has_abs(n: lang.NumExpr) -> bool:
    match n:
        case lang.Abs():
            return True
        case lang.Add(terms):
            return any(_has_abs(t) for t in terms)
        case lang.Mul(a, b):
            return _has_abs(a) or _has_abs(b)
        case lang.Div(a, _):
            return _has_abs(a)
    return False


def _neg(n: lang.NumExpr) -> lang.NumExpr:
    return lang.Mul(lang.Const(Fraction(-1)), n)


def nnf(n: lang.BoolExpr, negate: bool = False) -> lang.BoolExpr:
    """Negation normal form; abs() at the top of one side of a comparison is expanded."""
    match n:
        case lang.BoolConst(value):
            return lang.BoolConst(value != negate)
        case lang.Not(a):
            return nnf(a, not negate)
        case lang.And(values) | lang.Or(values):
            flip = isinstance(n, lang.And) == negate
            return (lang.Or if flip else lang.And)(tuple(nnf(v, negate) for v in values))
        case lang.Cmp(op, left, right):
            pass
        case _:
            raise lang.unknown_node(n)
    op = _NEGATE[op] if negate else op
    if isinstance(right, lang.Abs) and not _has_abs(left):
        left, right, op = right, left, lang.MIRROR[op]
    if isinstance(left, lang.Abs) and not _has_abs(right):
        a, b = left.operand, right
        if op in ("<", "<="):
            return lang.And((lang.Cmp(op, a, b), lang.Cmp(op, _neg(a), b)))
        if op in (">", ">="):
            return lang.Or((lang.Cmp(op, a, b), lang.Cmp(op, _neg(a), b)))
        eq = lang.And(
            (
                lang.Cmp(">=", b, lang.Const(Fraction(0))),
                lang.Or((lang.Cmp("==", a, b), lang.Cmp("==", _neg(a), b))),
            )
        )
        return eq if op == "==" else nnf(eq, True)
    if op == "!=":
        return lang.Or((lang.Cmp("<", left, right), lang.Cmp(">", left, right)))
    return lang.Cmp(op, left, right)


@dataclass(frozen=True)
class BoundAtom:
    """``lo <= x[var] <= hi`` (float32 or integer ends, already rounded inward)."""

    var: int
    lo: float
    hi: float


@dataclass(frozen=True)
class LinearAtom:
    """``lo <= sum(coefs[k] * x[vars[k]]) <= hi`` over integral features, integer coefs."""

    vars: tuple
    coefs: tuple
    lo: float
    hi: float


@dataclass(frozen=True)
class MovingAtom:
    """``lo <= moving(chains) <= hi``: changes between consecutive frames over ``chains``."""

    chains: tuple
    lo: float
    hi: float


@dataclass(frozen=True)
class MixedAtom:
    """``sum(coefs * vars) + sum(c * moving(chains) for c, chains in terms) op bound``.

    ``op`` is one of ``"<="``, ``"<"``, ``"=="``; coefficients are exact Fractions.
    """

    vars: tuple
    coefs: tuple
    terms: tuple
    op: str
    bound: Fraction


@dataclass(frozen=True)
class OpaqueAtom:
    """A literal intervals do not decide: left to z3."""


@dataclass(frozen=True)
class ConstAtom:
    """A literal that is constantly ``value``."""

    value: bool


Atom = BoundAtom | LinearAtom | MovingAtom | MixedAtom | OpaqueAtom | ConstAtom


def _clamp(r: tuple, lo: float, hi: float) -> tuple[float, float]:
    """An inclusive integer range clamped to ``[lo - 1, hi + 1]`` (exactly; it may be huge)."""
    a, b = r
    a = a if a <= lo - 1 else min(a, hi + 1)
    b = b if b >= hi + 1 else max(b, lo - 1)
    return float(a), float(b)


#: Coefficients and bounds of "mixed" atoms stay below this (their sums are estimated
#: in float64 with an error bound, then computed exactly where the estimate is unsure).
_MIXED_MAX = 2.0**500


def _mixed(coeffs: dict, const: Fraction, moving: list, op: str) -> Atom:
    """``sum + const op 0`` as a :class:`MixedAtom`, or opaque if huge."""
    if op in (">", ">="):
        coeffs = {i: -v for i, v in coeffs.items()}
        moving = [(-c, m) for c, m in moving]
        const, op = -const, lang.MIRROR[op]
    bound = -const
    sizes = [abs(v) for v in coeffs.values()] + [abs(c) for c, _ in moving] + [abs(bound)]
    if max(sizes) >= _MIXED_MAX:
        return OpaqueAtom()
    order = sorted(coeffs)
    return MixedAtom(
        vars=tuple(order),
        coefs=tuple(coeffs[i] for i in order),
        terms=tuple((c, m.chains) for c, m in moving),
        op=op,
        bound=bound,
    )


def _int_range(op: str, q: Fraction) -> tuple[float, float] | None:
    """Integer ``v`` with ``v op q``, as an inclusive range; None if empty."""
    if op == "<=":
        return -math.inf, math.floor(q)
    if op == "<":
        return -math.inf, math.ceil(q) - 1
    if op == ">=":
        return math.ceil(q), math.inf
    if op == ">":
        return math.floor(q) + 1, math.inf
    assert op == "=="
    return (int(q), int(q)) if q.denominator == 1 else None


def _atom(cmp: lang.Cmp, schema) -> Atom:
    form = lang.linear_form(lang.Add((cmp.left, _neg(cmp.right))))
    if form is None:
        return OpaqueAtom()
    coeffs, const, moving = form.coeffs, form.const, form.moving
    op = cmp.op
    # Now: sum(coeffs) + sum(moving) + const  op  0.
    if not coeffs and not moving:
        ok = {"<": const < 0, "<=": const <= 0, "==": const == 0, ">": const > 0, ">=": const >= 0}
        return ConstAtom(ok[op])
    if moving:
        if coeffs or len(moving) > 1:
            return _mixed(coeffs, const, moving, op)
        c, m = moving[0]
        q = -const / c
        r = _int_range(op if c > 0 else lang.MIRROR[op], q)
        if r is None:
            return ConstAtom(False)
        top = len(m.chains) * (max((len(ch) for ch in m.chains), default=1) - 1)
        lo, hi = _clamp(r, 0, top)
        return MovingAtom(chains=m.chains, lo=lo, hi=hi)
    if len(coeffs) == 1:
        ((i, c),) = coeffs.items()
        q = -const / c
        op = op if c > 0 else lang.MIRROR[op]
        if schema.features[i].kind != "real":
            r = _int_range(op, q)
            if r is None:
                return ConstAtom(False)
            lo, hi = _clamp(r, float(schema.low[i]), float(schema.high[i]))
            return BoundAtom(var=i, lo=lo, hi=hi)
        lo, hi = -math.inf, math.inf
        if op == "<=":
            hi = _float32.floor(q)
        elif op == "<":
            hi = _float32.below(q)
        elif op == ">=":
            lo = _float32.ceil(q)
        elif op == ">":
            lo = _float32.above(q)
        else:
            lo, hi = _float32.ceil(q), _float32.floor(q)  # empty unless q is a float32
        return BoundAtom(var=i, lo=lo, hi=hi)
    if any(schema.features[i].kind == "real" for i in coeffs):
        return _mixed(coeffs, const, moving, op)
    scale = math.lcm(*(v.denominator for v in coeffs.values()))
    ints = {i: int(v * scale) for i, v in coeffs.items()}
    q = -const * scale
    r = _int_range(op, q)
    if r is None:
        return ConstAtom(False)
    # The vectorised sums are float64: exact only while every partial sum is an integer
    # below 2**53. Larger coefficients go to z3.
    reach = sum(
        abs(c) * max(abs(float(schema.low[i])), abs(float(schema.high[i]))) for i, c in ints.items()
    )
    if reach + max((abs(x) for x in r if math.isfinite(x)), default=0) >= 2**52:
        return _mixed(coeffs, const, moving, op)
    order = sorted(ints)
    return LinearAtom(vars=tuple(order), coefs=tuple(ints[i] for i in order), lo=r[0], hi=r[1])


def dnf(n: lang.BoolExpr) -> list[list[lang.BoolExpr]]:
    match n:
        case lang.Or(values):
            out = []
            for v in values:
                out += dnf(v)
                if len(out) > MAX_DISJUNCTS:
                    raise TooManyDisjuncts
            return out
        case lang.And(values):
            out = [[]]
            for v in values:
                out = [a + b for a in out for b in dnf(v)]
                if len(out) > MAX_DISJUNCTS:
                    raise TooManyDisjuncts
            return out
    return [[n]]


def literal(c: lang.BoolExpr, schema) -> Atom:
    """The atom of a DNF literal: a comparison or a constant."""
    match c:
        case lang.Cmp():
            return _atom(c, schema)
        case lang.BoolConst(value):
            return ConstAtom(bool(value))
    raise lang.unknown_node(c)
