"""The z3 side: encoding of conditions and leaf boxes, one solver per spec.

Features become z3 ``Bool`` (binary: about 3x faster than 0/1 integers on
grid-heavy conditions), ``Int`` (int) or ``Real`` constants; the
condition is asserted once and each leaf's box is guarded by an assumption
literal (``Implies(lit, box)``), so a query is ``solver.check(lit)`` and the
solver keeps what it learned between leaves. Box bounds are float32 values
taken as exact rationals, so the box is the exact float32 box of the leaf.

z3 reasons over the reals, but a state is float32. A SAT model's real values
are therefore snapped to float32 values inside the (float32-bounded) box —
the nearest, the one below and the one above — and the condition is
re-evaluated exactly on each candidate. If no candidate satisfies it (only
possible near a boundary, e.g. ``x + y == 0.1``), the leaf is asked again
over float32 values only (:meth:`Session.query_float32`): each real feature
is written ``x = a + k * u`` per float32 binade of its box (spacing ``u``,
integer ``k``), which is exact. Boxes spanning more than
:data:`MAX_SEGMENTS` binades get no second query and stay undecided, never
certified.
"""

from __future__ import annotations

import itertools
import math
import re
import time
from fractions import Fraction

import numpy as np
import z3

from .. import _float32
from . import lang

__all__ = ["MAX_SEGMENTS", "Session", "Vars", "encode"]

#: Most binades (constant-spacing runs of float32 values) encoded per real feature.
MAX_SEGMENTS = 300


def _val(q: Fraction, integral: bool):
    if integral and q.denominator == 1:
        return z3.IntVal(int(q))
    return z3.RealVal(q)


class Vars:
    """z3 constants for features: Bool for binary, Int for int, Real for real ones."""

    def __init__(self, schema, features, *, prefix: str = "x") -> None:
        self.kind = {}
        self.consts = {}
        self._num = {}
        for i in sorted(set(int(f) for f in features)):
            kind = schema.features[i].kind
            self.kind[i] = "bool" if kind == "binary" else kind
            make = {"bool": z3.Bool, "int": z3.Int, "real": z3.Real}[self.kind[i]]
            self.consts[i] = make(f"{prefix}{i}")

    def __iter__(self):
        return iter(self.consts)

    def num(self, i: int):
        """The feature as a number (a Bool becomes If(b, 1, 0))."""
        if i not in self._num:
            x = self.consts[i]
            self._num[i] = z3.If(x, 1, 0) if self.kind[i] == "bool" else x
        return self._num[i]

    def ge(self, i: int, v: float):
        """``x_i >= v`` for a float32 (or integer) bound ``v``."""
        x, kind = self.consts[i], self.kind[i]
        if kind == "bool":
            return z3.BoolVal(True) if v <= 0 else x if v <= 1 else z3.BoolVal(False)
        if np.isinf(v):  # an empty or unbounded side (a threshold beyond the float32 range)
            return z3.BoolVal(v < 0)
        return x >= _val(Fraction(float(v)), kind == "int")

    def le(self, i: int, v: float):
        x, kind = self.consts[i], self.kind[i]
        if kind == "bool":
            return z3.BoolVal(True) if v >= 1 else z3.Not(x) if v >= 0 else z3.BoolVal(False)
        if np.isinf(v):
            return z3.BoolVal(v > 0)
        return x <= _val(Fraction(float(v)), kind == "int")

    def values(self, model) -> dict:
        """Every feature the model assigns: index -> float (Bool, Int) or Fraction (Real).

        Reads the model's own assignments once (``model.eval`` per constant is
        the slow path); features the model leaves out are unconstrained.
        """
        if not hasattr(self, "_by_name"):
            self._by_name = {str(c): i for i, c in self.consts.items()}
        # One sexpr() call and a small parser: the Python wrappers (and even the C
        # API through ctypes) cost several microseconds per constant.
        out = {}
        text = model.sexpr()
        for name in _NAMES.findall(text):  # everything the regex below cannot read
            i = self._by_name.get(name)
            if i is not None:
                out[i] = None
        for name, value in _DEFINE.findall(text):
            i = self._by_name.get(name)
            if i is None:
                continue
            q = _sexpr_number(value)
            if q is None:  # e.g. an algebraic number: the slow, general path
                out[i] = self.value(model, i)
            elif self.kind[i] == "real":
                out[i] = q
            else:
                out[i] = float(q)
        for i, v in out.items():
            if v is None:
                out[i] = self.value(model, i)
        return out

    def value(self, model, i: int) -> float | Fraction:
        v = model.eval(self.consts[i], model_completion=True)
        kind = self.kind[i]
        if kind == "bool":
            return 1.0 if z3.is_true(v) else 0.0
        if kind == "int":
            return float(v.as_long())
        if z3.is_algebraic_value(v):  # nonlinear models: an approximation is enough,
            v = v.approx(40)  # the float32 candidates made from it are re-checked exactly
        return v.as_fraction()


def encode(ir: lang.BoolExpr, xs: Vars):
    """The z3 expression of a bound condition."""

    def num(n: lang.NumExpr):
        match n:
            case lang.Const(value):
                return _val(value, value.denominator == 1)
            case lang.Var(i):
                return xs.num(i)
            case lang.Add(terms):
                return z3.Sum([num(t) for t in terms])
            case lang.Mul(a, b):
                return num(a) * num(b)
            case lang.Div(a, divisor):
                e = num(a)
                return (z3.ToReal(e) if e.is_int() else e) / z3.RealVal(divisor)
            case lang.Abs(a):
                e = num(a)
                return z3.If(e >= 0, e, -e)
            case lang.Moving(chains):
                return z3.Sum(
                    [changed(a, b) for chain in chains for a, b in itertools.pairwise(chain)]
                )
        raise lang.unknown_node(n)

    def changed(a: int, b: int):
        if xs.kind[a] == xs.kind[b] == "bool":
            return z3.If(z3.Xor(xs.consts[a], xs.consts[b]), 1, 0)
        return z3.If(xs.num(a) != xs.num(b), 1, 0)

    def boolean(n: lang.BoolExpr):
        match n:
            case lang.BoolConst(value):
                return z3.BoolVal(value)
            case lang.And(values):
                return z3.And([boolean(v) for v in values])
            case lang.Or(values):
                return z3.Or([boolean(v) for v in values])
            case lang.Not(a):
                return z3.Not(boolean(a))
            case lang.Cmp(op, left, right):
                a, b = num(left), num(right)
                match op:
                    case "<":
                        return a < b
                    case "<=":
                        return a <= b
                    case "==":
                        return a == b
                    case "!=":
                        return a != b
                    case ">":
                        return a > b
                    case ">=":
                        return a >= b
        raise lang.unknown_node(n)

    return boolean(ir)


class Session:
    """One z3 solver for one (tree, spec) pair.

    Parameters
    ----------
    schema : Schema
    condition : IR
        The bound condition.
    features : array of int
        The features to create constants for (the condition's, or all).
    domain_lo, domain_hi : ndarray
        The domain, :func:`._engine.domain_bounds` (exact float32 or integer values).
    timeout_ms : int or None
        Per-query timeout.
    """

    def __init__(self, *, schema, condition, features, domain_lo, domain_hi, timeout_ms=None):
        self.schema = schema
        self.condition = condition
        self.features = np.asarray(sorted(set(int(f) for f in features)), dtype=np.int64)
        self.xs = Vars(schema, self.features)
        self.dlo = domain_lo
        self.dhi = domain_hi
        self.solver = z3.Solver()
        self.timeout_ms = timeout_ms
        self._set_timeout(timeout_ms)
        for i in self.xs:
            if self.xs.kind[i] != "bool":
                self.solver.add(self.xs.ge(i, domain_lo[i]), self.xs.le(i, domain_hi[i]))
        self.solver.add(encode(condition, self.xs))
        self.queries = 0

    def query(self, key: int, lo: np.ndarray, hi: np.ndarray, *, extra: bool = True):
        """Check one leaf box (full-width ``lo``/``hi``); returns ``(result, model-or-reason)``.

        ``extra`` is ANDed in (the leaf's "action is forbidden" flag in solver-only mode).
        """
        lit = z3.Bool(f"leaf{key}")
        parts = [] if extra else [z3.BoolVal(False)]
        for i in self.xs:
            if lo[i] > self.dlo[i]:
                parts.append(self.xs.ge(i, lo[i]))
            if hi[i] < self.dhi[i]:
                parts.append(self.xs.le(i, hi[i]))
        if parts:
            self.solver.add(z3.Implies(lit, z3.And(parts)))
        self.queries += 1
        result = self.solver.check(lit)
        if result == z3.sat:
            return "sat", self.solver.model()
        if result == z3.unsat:
            return "unsat", None
        return "unknown", self.solver.reason_unknown()

    def query_float32(self, key: int, lo: np.ndarray, hi: np.ndarray, *, model=None):
        """Re-ask one leaf with every real feature restricted to float32 values (exact).

        A portfolio, under one deadline (the per-query timeout):

        1. *Simple values* (only with z3's real ``model``): every real feature
           but one is fixed to a float32 value with few significant bits next
           to the model's; z3 solves for the last one over the reals, and its
           answer is snapped to float32 values and checked exactly. This finds
           states like ``x * y == 1`` at ``x = 2, y = 0.5`` at once.
        2. *Lattice*: each real feature is a multiple of the smallest float32
           spacing in its box, ``x = u * n`` with integer ``n``. That is a
           superset of its float32 values, so UNSAT is exact (a sum of float32
           values is dyadic: ``x + y == 0.1`` has no solution); a model is used
           if its values are float32 and satisfy the condition.
        3. *Binades*: each real feature is ``x = a + k * u`` per float32 binade
           of its box (spacing ``u``, integer ``k``), which is exactly its set
           of float32 values.

        Returns ``("sat", state)``, ``("unsat", None)`` or ``("unknown", reason)``.
        """
        deadline = None if self.timeout_ms is None else time.monotonic() + self.timeout_ms / 1000
        reals = [i for i in self.xs if self.xs.kind[i] == "real"]
        try:
            if model is not None and reals:
                x = self._simple_values(key, lo, hi, model, reals, deadline)
                if x is not None:
                    return "sat", x
            if reals:
                result, x = self._lattice(key, lo, hi, reals, deadline)
                if result == "unsat" or x is not None:
                    return result, x
            return self._binades(key, lo, hi, deadline)
        finally:
            self._set_timeout(self.timeout_ms)

    def _set_timeout(self, ms) -> None:
        # z3 reads 0 as "no timeout"; an unset timeout stays unset.
        if ms is not None:
            self.solver.set("timeout", max(1, int(ms)))

    def _remaining(self, deadline, cap_s: float | None = None):
        """Milliseconds left before ``deadline`` (at most ``cap_s``), or None if unbounded."""
        left = None if deadline is None else (deadline - time.monotonic()) * 1000
        if cap_s is not None:
            left = cap_s * 1000 if left is None else min(left, cap_s * 1000)
        return left

    def _ask(self, deadline, cap_s=None):
        left = self._remaining(deadline, cap_s)
        if left is not None and left < 1:
            return z3.unknown
        self._set_timeout(left)
        self.queries += 1
        result = self.solver.check()
        if result == z3.unknown and "interrupted" in self.solver.reason_unknown():
            raise KeyboardInterrupt  # Ctrl-C during a step whose "unknown" would be skipped
        return result

    def _box(self, lo, hi):
        return [c for i in self.xs for c in (self.xs.ge(i, lo[i]), self.xs.le(i, hi[i]))]

    def _state(self, lo, model) -> np.ndarray:
        x = lo.astype(np.float64).copy()
        for i, v in self.xs.values(model).items():
            x[i] = float(v)
        return x

    def _fits(self, x: np.ndarray) -> bool:
        """Is ``x`` a float32 state on which the condition holds exactly?"""
        x32 = x.astype(np.float32)
        return bool((x32.astype(np.float64) == x).all()) and bool(
            lang.evaluate(self.condition, x32)
        )

    def _simple_values(self, key, lo, hi, model, reals, deadline):
        values = self.xs.values(model)
        tried = set()
        s = self.solver
        for j in reals[:4]:
            others = [i for i in reals if i != j]
            for bits, rnd in itertools.product((24, 1, 2, 4, 8), (math.floor, math.ceil)):
                fixed = tuple(
                    _simple(values.get(i, Fraction(0)), bits, rnd, lo[i], hi[i]) for i in others
                )
                if (j, fixed) in tried:
                    continue
                tried.add((j, fixed))
                s.push()
                try:
                    s.add(*self._box(lo, hi))
                    s.add(
                        *(
                            self.xs.consts[i] == z3.RealVal(Fraction(v))
                            for i, v in zip(others, fixed, strict=True)
                        )
                    )
                    # Over the reals (fast): x_j's solutions given the others, snapped to
                    # float32 values and checked exactly like any model.
                    if self._ask(deadline, cap_s=0.1) == z3.sat:
                        for x in self.witnesses(s.model(), lo, hi):
                            if self._fits(x):
                                return x
                finally:
                    s.pop()
        return None

    def _lattice(self, key, lo, hi, reals, deadline):
        s = self.solver
        s.push()
        try:
            s.add(*self._box(lo, hi))
            for i in reals:
                near = 0.0 if lo[i] <= 0 <= hi[i] else min(abs(lo[i]), abs(hi[i]))
                u = Fraction(float(max(np.spacing(np.float32(near)), np.float32(2.0**-149))))
                n = z3.Int(f"n{key}_{i}")
                s.add(self.xs.consts[i] == z3.RealVal(u) * z3.ToReal(n))
            result = self._ask(deadline, cap_s=None if deadline is not None else 2.0)
            if result == z3.unsat:
                return "unsat", None
            if result == z3.sat:
                x = self._state(lo, s.model())
                if self._fits(x):
                    return "sat", x
            return "unknown", None
        finally:
            s.pop()

    def _binades(self, key, lo, hi, deadline):
        s = self.solver
        s.push()
        try:
            s.add(*self._box(lo, hi))
            for i in self.xs:
                if self.xs.kind[i] != "real":
                    continue
                segments = _float32.segments(lo[i], hi[i], limit=MAX_SEGMENTS)
                if segments is None:
                    return (
                        "unknown",
                        f"the box of feature {i} spans more than {MAX_SEGMENTS} float32 binades",
                    )
                s.add(_on_segments(self.xs.consts[i], segments, f"k{key}_{i}"))
            result = self._ask(deadline)
            if result == z3.unsat:
                return "unsat", None
            if result != z3.sat:
                return "unknown", s.reason_unknown()
            return "sat", self._state(lo, s.model())
        finally:
            s.pop()

    def witnesses(self, model, lo: np.ndarray, hi: np.ndarray):
        """float32 candidate states from a z3 model, inside the box ``lo..hi``."""
        base = lo.astype(np.float64).copy()
        reals = []
        assigned = self.xs.values(model)
        for i in self.xs:
            if i not in assigned:  # unconstrained by the model: z3's default if in the box
                default = 0.0 if lo[i] <= 0 <= hi[i] else lo[i]
                base[i] = default
                continue
            v = assigned[i]
            if self.xs.kind[i] != "real":
                base[i] = v
            else:
                reals.append((i, _float32.snaps(v, lo[i], hi[i])))
                base[i] = reals[-1][1][0]
        if not reals:
            yield base
            return
        choices = [c for _, c in reals]
        combos = itertools.product(*choices) if len(reals) <= 4 else zip(*choices, strict=False)
        for combo in combos:
            x = base.copy()
            for (i, _), v in zip(reals, combo, strict=True):
                x[i] = v
            yield x


_DEFINE = re.compile(
    r"\(define-fun (\S+) \(\) (?:Bool|Int|Real)\s+((?:[^()]|\((?:[^()]|\([^()]*\))*\))*?)\)(?=\n|$)"
)
_NAMES = re.compile(r"\(define-fun (\S+) \(\)")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


def _sexpr_number(text: str) -> Fraction | None:
    """``true``/``false``, ``4``, ``1.5``, ``(- x)`` and ``(/ x y)`` as a Fraction; else None."""
    text = text.strip()
    if text == "true":
        return Fraction(1)
    if text == "false":
        return Fraction(0)
    if _NUMBER.fullmatch(text):
        return Fraction(text)
    if text.startswith("(- ") and text.endswith(")"):
        inner = _sexpr_number(text[3:-1])
        return None if inner is None else -inner
    if text.startswith("(/ ") and text.endswith(")"):
        body = text[3:-1].strip()
        depth = 0
        for k, ch in enumerate(body):
            depth += ch == "("
            depth -= ch == ")"
            if ch == " " and depth == 0:
                a, b = _sexpr_number(body[:k]), _sexpr_number(body[k + 1 :])
                return None if a is None or b is None or b == 0 else a / b
    return None


def _on_segments(x, segments, prefix: str):
    """``x`` is one of the float32 values that ``segments`` list (an integer per binade)."""
    options = []
    for n, (a, u, count) in enumerate(segments):
        k = z3.Int(f"{prefix}_{n}")
        options.append(z3.And(k >= 0, k <= count, x == z3.RealVal(a) + z3.RealVal(u) * k))
    return z3.Or(options)


def _simple(q: Fraction, bits: int, rnd, lo: float, hi: float) -> float:
    """A float32 value in ``[lo, hi]`` next to ``q`` with at most ``bits`` significant bits,
    rounded with ``rnd`` (floor or ceil)."""
    v = min(max(float(q), lo), hi)
    if v == 0:
        return v
    m, e = math.frexp(v)
    r = math.ldexp(rnd(m * 2**bits), e - bits)
    r = float(np.float32(r))
    return min(max(r, lo), hi)
