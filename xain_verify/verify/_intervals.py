"""Vectorised interval (box) reasoning over all leaves of a tree at once.

The condition is put in negation normal form and expanded into a disjunction
of conjunctions of atoms (DNF, capped at :data:`MAX_DISJUNCTS`). An atom is
one of

``bound``
    ``c*x + k op 0`` over one feature: folded into the box exactly (float32
    rounding inward for real features, integer rounding for integral ones).
``linear``
    ``a <= sum(c_i * x_i) <= b`` over integral features, integer ``c_i``.
``moving``
    ``a <= moving(P) <= b``: the number of changes between consecutive frames
    over the grid positions ``P``.
``opaque``
    anything else (several real features, products, nested ``abs``): the
    conjunction is left to z3 unless another atom already refutes it.

For one leaf and one conjunction the engine tightens the box by the bounds,
then propagates the linear atoms to a fixpoint: an atom whose minimum over the
box equals its upper limit forces every one of its variables to the endpoint
that minimises it (and symmetrically), which is exact. It then claims

* UNSAT when the box is empty or some atom's exact range misses its limits
  (ranges of linear and moving terms over a box are exact: each variable or
  grid position contributes independently);
* SAT only when every atom that the box does not already satisfy (an "active"
  atom) is satisfiable on its own, exactly, and no two active atoms share a
  variable that is still free: then their choices combine. A linear atom with
  unit coefficients takes every integer in its range; any other atom is
  claimed only when its minimum or its maximum, attained at a corner, lies
  inside its limits; a moving atom that fails this is decided on its exact
  set of achievable totals (a subset-sum over grid positions, each of which
  can change 0, 1 or 2 times depending on which frames are fixed).

A box left UNKNOWN (atoms sharing free cells, say ``moving_cells < 1 and
any(front)``) is split on a free integral variable, up to a budget of parts
(:meth:`Program.decide_split`): SAT if a part is, UNSAT if all parts are.
Anything still UNKNOWN goes to z3. Every SAT claim comes with a witness
built from the same box (:func:`witness`), which the engine replays.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .. import _float32
from . import lang as E

__all__ = ["MAX_DISJUNCTS", "SAT", "UNKNOWN", "UNSAT", "Program"]

#: Beyond this many disjuncts the condition is left to z3 as a whole.
MAX_DISJUNCTS = 256
#: Leaves handled per vectorised block (bounds the temporary memory).
BLOCK = 4096

UNSAT, SAT, UNKNOWN = 0, 1, 2

# ----------------------------------------------------------------------------- lowering

_NEGATE = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}
_FLIP = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}


class _Opaque(Exception):
    pass


def _has_abs(n: E.NumExpr) -> bool:
    match n:
        case E.Abs():
            return True
        case E.Add(terms):
            return any(_has_abs(t) for t in terms)
        case E.Mul(a, b):
            return _has_abs(a) or _has_abs(b)
        case E.Div(a, _):
            return _has_abs(a)
    return False


def _neg(n: E.NumExpr) -> E.NumExpr:
    return E.Mul(E.Const(Fraction(-1)), n)


def _nnf(n: E.BoolExpr, negate: bool = False) -> E.BoolExpr:
    """Negation normal form; abs() at the top of one side of a comparison is expanded."""
    match n:
        case E.BoolConst(value):
            return E.BoolConst(value != negate)
        case E.Not(a):
            return _nnf(a, not negate)
        case E.And(values) | E.Or(values):
            flip = isinstance(n, E.And) == negate
            return (E.Or if flip else E.And)(tuple(_nnf(v, negate) for v in values))
        case E.Cmp(op, left, right):
            pass
        case _:
            raise E.unknown_node(n)
    op = _NEGATE[op] if negate else op
    if isinstance(right, E.Abs) and not _has_abs(left):
        left, right, op = right, left, _FLIP[op]
    if isinstance(left, E.Abs) and not _has_abs(right):
        a, b = left.operand, right
        if op in ("<", "<="):
            return E.And((E.Cmp(op, a, b), E.Cmp(op, _neg(a), b)))
        if op in (">", ">="):
            return E.Or((E.Cmp(op, a, b), E.Cmp(op, _neg(a), b)))
        eq = E.And(
            (
                E.Cmp(">=", b, E.Const(Fraction(0))),
                E.Or((E.Cmp("==", a, b), E.Cmp("==", _neg(a), b))),
            )
        )
        return eq if op == "==" else _nnf(eq, True)
    if op == "!=":
        return E.Or((E.Cmp("<", left, right), E.Cmp(">", left, right)))
    return E.Cmp(op, left, right)


def _linear(n: E.NumExpr):
    """``(coeffs, const, moving)`` with moving a list of ``(coef, Moving)``; raises _Opaque."""
    match n:
        case E.Const(value):
            return {}, value, []
        case E.Var(i):
            return {i: Fraction(1)}, Fraction(0), []
        case E.Moving():
            return {}, Fraction(0), [(Fraction(1), n)]
        case E.Add(terms):
            coeffs, const, moving = {}, Fraction(0), []
            for t in terms:
                c2, k2, m2 = _linear(t)
                for i, v in c2.items():
                    coeffs[i] = coeffs.get(i, 0) + v
                const += k2
                moving += m2
            return {i: v for i, v in coeffs.items() if v != 0}, const, moving
        case E.Div(other, divisor):
            scale = 1 / divisor
        case E.Mul(a, b):
            lc, rc = _const(a), _const(b)
            if lc is None and rc is None:
                raise _Opaque  # a product of two non-constants: relational, for z3
            scale, other = (lc, b) if lc is not None else (rc, a)
        case E.Abs():
            raise _Opaque
        case _:
            raise E.unknown_node(n)
    c2, k2, m2 = _linear(other)
    return (
        {i: v * scale for i, v in c2.items() if v * scale != 0},
        k2 * scale,
        [(c * scale, m) for c, m in m2 if c * scale != 0],
    )


def _const(n):
    try:
        c, k, m = _linear(n)
    except _Opaque:
        return None
    return k if not c and not m else None


@dataclass
class _Atom:
    kind: str  # "bound", "linear", "moving", "mixed", "opaque", "true", "false"
    var: int = -1
    lo: float = -math.inf
    hi: float = math.inf
    vars: tuple = ()
    coefs: tuple = ()
    chains: tuple = ()
    # "mixed": sum(coefs * vars) + sum(c * moving(chains) for c, chains in terms) op bound,
    # op one of "<=", "<", "==", with exact Fraction coefficients.
    terms: tuple = ()
    op: str = ""
    bound: Fraction = Fraction(0)


def _clamp(r: tuple, lo: float, hi: float) -> tuple[float, float]:
    """An inclusive integer range clamped to ``[lo - 1, hi + 1]`` (exactly; it may be huge)."""
    a, b = r
    a = a if a <= lo - 1 else min(a, hi + 1)
    b = b if b >= hi + 1 else max(b, lo - 1)
    return float(a), float(b)


#: Coefficients and bounds of "mixed" atoms stay below this (their sums are estimated
#: in float64 with an error bound, then computed exactly where the estimate is unsure).
_MIXED_MAX = 2.0**500


def _mixed(coeffs: dict, const: Fraction, moving: list, op: str) -> _Atom:
    """``sum + const op 0`` as a "mixed" atom (see :class:`_Atom`), or opaque if huge."""
    if op in (">", ">="):
        coeffs = {i: -v for i, v in coeffs.items()}
        moving = [(-c, m) for c, m in moving]
        const, op = -const, _FLIP[op]
    bound = -const
    sizes = [abs(v) for v in coeffs.values()] + [abs(c) for c, _ in moving] + [abs(bound)]
    if max(sizes) >= _MIXED_MAX:
        return _Atom("opaque")
    order = sorted(coeffs)
    return _Atom(
        "mixed",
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


def _atom(cmp: E.Cmp, schema) -> _Atom:
    try:
        coeffs, const, moving = _linear(E.Add((cmp.left, _neg(cmp.right))))
    except _Opaque:
        return _Atom("opaque")
    op = cmp.op
    # Now: sum(coeffs) + sum(moving) + const  op  0.
    if not coeffs and not moving:
        ok = {"<": const < 0, "<=": const <= 0, "==": const == 0, ">": const > 0, ">=": const >= 0}
        return _Atom("true" if ok[op] else "false")
    if moving:
        if coeffs or len(moving) > 1:
            return _mixed(coeffs, const, moving, op)
        c, m = moving[0]
        q = -const / c
        r = _int_range(op if c > 0 else _FLIP[op], q)
        if r is None:
            return _Atom("false")
        top = len(m.chains) * (max((len(ch) for ch in m.chains), default=1) - 1)
        lo, hi = _clamp(r, 0, top)
        return _Atom("moving", lo=lo, hi=hi, chains=m.chains)
    if len(coeffs) == 1:
        ((i, c),) = coeffs.items()
        q = -const / c
        op = op if c > 0 else _FLIP[op]
        if schema.features[i].kind != "real":
            r = _int_range(op, q)
            if r is None:
                return _Atom("false")
            lo, hi = _clamp(r, float(schema.low[i]), float(schema.high[i]))
            return _Atom("bound", var=i, lo=lo, hi=hi)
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
        return _Atom("bound", var=i, lo=lo, hi=hi)
    if any(schema.features[i].kind == "real" for i in coeffs):
        return _mixed(coeffs, const, moving, op)
    scale = math.lcm(*(v.denominator for v in coeffs.values()))
    ints = {i: int(v * scale) for i, v in coeffs.items()}
    q = -const * scale
    r = _int_range(op, q)
    if r is None:
        return _Atom("false")
    # The vectorised sums are float64: exact only while every partial sum is an integer
    # below 2**53. Larger coefficients go to z3.
    reach = sum(
        abs(c) * max(abs(float(schema.low[i])), abs(float(schema.high[i]))) for i, c in ints.items()
    )
    if reach + max((abs(x) for x in r if math.isfinite(x)), default=0) >= 2**52:
        return _mixed(coeffs, const, moving, op)
    order = sorted(ints)
    return _Atom("linear", lo=r[0], hi=r[1], vars=tuple(order), coefs=tuple(ints[i] for i in order))


def _dnf(n: E.BoolExpr) -> list[list[E.BoolExpr]]:
    match n:
        case E.Or(values):
            out = []
            for v in values:
                out += _dnf(v)
                if len(out) > MAX_DISJUNCTS:
                    raise _Opaque
            return out
        case E.And(values):
            out = [[]]
            for v in values:
                out = [a + b for a in out for b in _dnf(v)]
                if len(out) > MAX_DISJUNCTS:
                    raise _Opaque
            return out
    return [[n]]


# ----------------------------------------------------------------------------- programs


def _frozen(*arrays):
    for a in arrays:
        a.flags.writeable = False
    return arrays


@functools.cache  # a pure function of the frame count, and every Program needs it
def _moving_tables(n_frames: int):
    """min/max changes and the argmin/argmax bit pattern for every per-frame code.

    Per frame a grid position is fixed 0 (code 0), fixed 1 (code 1) or free
    (code 2); the chain's code is ``sum(code_f * 3**f)``. Read-only arrays.
    """
    size = 3**n_frames
    lo = np.zeros(size, dtype=np.int64)
    hi = np.zeros(size, dtype=np.int64)
    arg_lo = np.zeros((size, n_frames), dtype=np.int64)
    arg_hi = np.zeros((size, n_frames), dtype=np.int64)
    for code in range(size):
        digits = [(code // 3**f) % 3 for f in range(n_frames)]
        options = [(d,) if d < 2 else (0, 1) for d in digits]
        best = None
        for bits in itertools.product(*options):
            ch = sum(a != b for a, b in itertools.pairwise(bits))
            if best is None or ch < best[0]:
                best = (ch, bits)
            if ch >= hi[code]:
                hi[code], arg_hi[code] = ch, bits
        lo[code], arg_lo[code] = best
    return _frozen(lo, hi, arg_lo, arg_hi)


@functools.cache
def _moving_sets(n_frames: int):
    """For every per-frame code: the bitmask of achievable change counts, and a
    bit pattern achieving each count (``-1`` rows where it is not achievable).
    Read-only arrays."""
    size = 3**n_frames
    sets = np.zeros(size, dtype=np.int64)
    arg = np.full((size, n_frames, n_frames), -1, dtype=np.int64)
    for code in range(size):
        digits = [(code // 3**f) % 3 for f in range(n_frames)]
        for bits in itertools.product(*[(d,) if d < 2 else (0, 1) for d in digits]):
            ch = sum(a != b for a, b in itertools.pairwise(bits))
            if not sets[code] >> ch & 1:
                sets[code] |= 1 << ch
                arg[code, ch] = bits
    return _frozen(sets, arg)


class _MixedAtom:
    """A "mixed" atom in local column numbers, with float64 copies of its constants."""

    def __init__(self, a: _Atom, local: dict) -> None:
        self.op = a.op
        self.vars = a.vars
        self.bound = a.bound
        self.bound_f = float(a.bound)
        self.cols = np.array([local[v] for v in a.vars], dtype=np.int64)
        self.coefs = a.coefs
        self.coefs_f = np.array([float(c) for c in a.coefs], dtype=np.float64)
        self.moving = [
            (c, float(c), np.array([[local[v] for v in ch] for ch in chains], dtype=np.int64))
            for c, chains in a.terms
        ]
        self.columns = set(self.cols.tolist())
        for *_, ch in self.moving:
            self.columns |= set(ch.ravel().tolist())
        self.n_terms = len(self.coefs) + len(self.moving)


class _Conjunct:
    """One conjunction of atoms, with its support in local column numbers."""

    def __init__(self, atoms: list[_Atom], n_features: int) -> None:
        self.integral = False  # set by Program: every support feature integral
        self.opaque = any(a.kind == "opaque" for a in atoms)
        self.false = any(a.kind == "false" for a in atoms)
        support = set()
        for a in atoms:
            if a.kind == "bound":
                support.add(a.var)
            elif a.kind == "linear":
                support.update(a.vars)
            elif a.kind == "moving":
                for chain in a.chains:
                    support.update(chain)
            elif a.kind == "mixed":
                support.update(a.vars)
                for _, chains in a.terms:
                    for chain in chains:
                        support.update(chain)
        self.support = np.array(sorted(support), dtype=np.int64)
        local = {int(v): k for k, v in enumerate(self.support)}
        self.blo = np.full(len(local), -np.inf)
        self.bhi = np.full(len(local), np.inf)
        for a in atoms:
            if a.kind == "bound":
                k = local[a.var]
                self.blo[k] = max(self.blo[k], a.lo)
                self.bhi[k] = min(self.bhi[k], a.hi)
        self.linear = [
            (np.array([local[v] for v in a.vars]), np.array(a.coefs, dtype=np.float64), a.lo, a.hi)
            for a in atoms
            if a.kind == "linear"
        ]
        self.moving = [
            (np.array([[local[v] for v in ch] for ch in a.chains], dtype=np.int64), a.lo, a.hi)
            for a in atoms
            if a.kind == "moving"
        ]
        self.mixed = [_MixedAtom(a, local) for a in atoms if a.kind == "mixed"]
        # Columns of the bounds and the linear atoms: a box already empty there, or whose
        # linear range misses its limits, is UNSAT whatever the wide atoms (moving, mixed)
        # say. Deciding that on these few columns first spares gathering the whole support
        # (every grid cell, for a moving count) for such rows. None when it spares nothing.
        cheap = set(np.flatnonzero(np.isfinite(self.blo) | np.isfinite(self.bhi)).tolist())
        for cols, *_ in self.linear:
            cheap.update(cols.tolist())
        self.cheap = (
            np.array(sorted(cheap), dtype=np.int64)
            if cheap and len(cheap) < self.support.size and (self.moving or self.mixed)
            else None
        )
        # Which pairs of (linear + moving + mixed) atoms share a variable.
        cols = (
            [set(c.tolist()) for c, *_ in self.linear]
            + [set(ch.ravel().tolist()) for ch, *_ in self.moving]
            + [m.columns for m in self.mixed]
        )
        self.overlaps = [
            (i, j, np.array(sorted(cols[i] & cols[j]), dtype=np.int64))
            for i in range(len(cols))
            for j in range(i + 1, len(cols))
            if cols[i] & cols[j]
        ]


class Program:
    """A condition compiled for interval reasoning over one schema.

    Attributes
    ----------
    decidable : bool
        False when the condition could not be expanded (too many disjuncts):
        intervals then decide nothing and every candidate leaf goes to z3.
    """

    def __init__(self, condition, schema) -> None:
        self.schema = schema
        self.n_frames = len(schema.grid.frames) if schema.grid is not None else 1
        self._tables = _moving_tables(self.n_frames)
        self._sets, self._arg_by = _moving_sets(self.n_frames)
        try:
            disjuncts = _dnf(_nnf(condition))
        except _Opaque:
            self.decidable = False
            self.conjuncts = []
            self._disjuncts = []
            self.split_vars = np.empty(0, dtype=np.int64)
            return
        self.decidable = True
        self._disjuncts = disjuncts
        conj = [
            _Conjunct(
                [_literal(c, schema) for c in d],
                schema.n_features,
            )
            for d in disjuncts
        ]
        self.conjuncts = [c for c in conj if not c.false]
        for c in self.conjuncts:
            c.integral = all(schema.features[int(v)].kind != "real" for v in c.support)
        # Variables to case-split on when a box stays UNKNOWN: integral ones of the
        # non-opaque conjuncts, those shared between atoms first.
        shared, other = [], []
        for c in self.conjuncts:
            if c.opaque:
                continue
            for _, _, cols in c.overlaps:
                shared += c.support[cols].tolist()
            other += c.support.tolist()
        order = list(dict.fromkeys(shared + other))
        self.split_vars = np.array(
            [v for v in order if schema.features[v].kind != "real"], dtype=np.int64
        )

    def decomposition(self):
        """``(interval_part, z3_part)`` when the condition splits into independent parts.

        For a single conjunction containing opaque atoms: the opaque atoms and
        every atom sharing a variable with them (transitively) form the z3 part;
        the rest, on disjoint variables, the interval part. A state satisfies
        the condition iff its two projections satisfy the parts, so the parts
        can be decided separately and their witnesses merged. None otherwise.
        """
        if not self.decidable or len(self.conjuncts) != 1 or not self.conjuncts[0].opaque:
            return None
        (literals,) = [
            d
            for d in self._disjuncts
            if not _Conjunct(
                [_literal(c, self.schema) for c in d],
                self.schema.n_features,
            ).false
        ]
        kinds = [_literal(c, self.schema).kind for c in literals]
        vars_ = [E.variables(c) for c in literals]
        in_z3 = [k == "opaque" for k in kinds]
        z3_vars = set().union(*(v for v, z in zip(vars_, in_z3, strict=True) if z))
        changed = True
        while changed:
            changed = False
            for n, v in enumerate(vars_):
                if not in_z3[n] and v & z3_vars:
                    in_z3[n] = changed = True
                    z3_vars |= v
        rest = [c for c, z in zip(literals, in_z3, strict=True) if not z]
        z3_part = [c for c, z in zip(literals, in_z3, strict=True) if z]
        if not rest:
            return None
        return E.And(tuple(rest)), E.And(tuple(z3_part))

    # -- vectorised decision
    def decide(self, LO: np.ndarray, HI: np.ndarray, *, witnesses: bool = False, rows=None):
        """Status (UNSAT, SAT or UNKNOWN) of each row's box, shape ``(n,)``.

        With ``witnesses=True`` also return an array with one state per SAT
        row (in row order): inside the row's box and satisfying the condition.
        With ``rows``, decide the boxes ``LO[rows]``, ``HI[rows]`` (reading only
        the columns the condition uses: no copy of whole rows).
        """
        if rows is None:
            rows = np.arange(LO.shape[0])
        n = rows.size
        if not self.decidable:
            out = np.full(n, UNKNOWN, dtype=np.int8)
            return (out, np.empty((0, LO.shape[1]))) if witnesses else out
        out = np.full(n, UNSAT, dtype=np.int8)
        found = []
        for start in range(0, n, BLOCK):
            sl = slice(start, min(start + BLOCK, n))
            block = rows[sl]
            status = np.full(block.size, UNSAT, dtype=np.int8)
            # Witness values per conjunct, for the rows it made SAT first (a SAT row stays
            # SAT): only SAT rows get a full-width state, at the end of the block.
            parts = []
            for c in self.conjuncts:
                # The rows the cheap columns leave open (the others are UNSAT for c).
                keep = self._may_hold(c, LO, HI, block)
                s_keep, lo, hi, active, ranges = self._conjunct(c, LO, HI, block[keep])
                if witnesses:
                    new = np.flatnonzero((s_keep == SAT) & (status[keep] != SAT))
                    if new.size and lo is not None:
                        values = self._build(
                            c,
                            lo[new],
                            hi[new],
                            [act[new] for act in active],
                            [tuple(x[new] for x in r) for r in ranges],
                        )
                        parts.append((keep[new], c.support, values))
                s = np.full(block.size, UNSAT, dtype=np.int8)
                s[keep] = s_keep
                # Any SAT disjunct decides SAT; otherwise any UNKNOWN one leaves it open.
                status = np.where(
                    (status == SAT) | (s == SAT),
                    SAT,
                    np.where((status == UNKNOWN) | (s == UNKNOWN), UNKNOWN, UNSAT),
                ).astype(np.int8)
            out[sl] = status
            if witnesses:
                sat = np.flatnonzero(status == SAT)
                # The box's lower corner elsewhere (fancy indexing copies already).
                W = LO[block[sat]].astype(np.float64, copy=False)
                at = np.full(status.size, -1)
                at[sat] = np.arange(sat.size)
                for new, support, values in parts:
                    W[at[new][:, None], support] = values
                found.append(W)
        if not witnesses:
            return out
        return out, (np.concatenate(found) if found else np.empty((0, LO.shape[1])))

    def _may_hold(self, c: _Conjunct, LO, HI, block) -> np.ndarray:
        """Positions in ``block`` whose box is not refuted by ``c``'s bounds and linear
        atoms alone (read on :attr:`_Conjunct.cheap` only).

        Exact: :meth:`_conjunct` finds every other row UNSAT too, since tightening
        a box (bounds, then forcing) only shrinks each linear atom's range.
        """
        if c.cheap is None:
            return np.arange(block.size)
        at = np.ix_(block, c.support[c.cheap])
        lo = np.maximum(LO[at], c.blo[c.cheap])
        hi = np.minimum(HI[at], c.bhi[c.cheap])
        ok = ~(lo > hi).any(1)  # the same comparisons as _conjunct's, NaN-free or not
        pos = {int(v): k for k, v in enumerate(c.cheap.tolist())}
        for cols, coef, a, b in c.linear:
            ix = [pos[int(v)] for v in cols.tolist()]
            L, H = lo[:, ix], hi[:, ix]
            p = coef > 0
            m = np.where(p, coef * L, coef * H).sum(1)
            M = np.where(p, coef * H, coef * L).sum(1)
            ok &= ~((M < a) | (m > b))
        return np.flatnonzero(ok)

    def _conjunct(self, c: _Conjunct, LO, HI, block):
        n = block.size
        if c.support.size == 0:
            s = UNKNOWN if c.opaque else SAT
            return np.full(n, s, dtype=np.int8), None, None, [], []
        at = np.ix_(block, c.support)
        lo = np.maximum(LO[at], c.blo)
        hi = np.minimum(HI[at], c.bhi)
        if c.integral and lo.size and max(np.abs(lo).max(), np.abs(hi).max()) <= 100:
            # Grid cells and small integers: the same values in int8, 8x less memory to
            # stream through in the passes below.
            lo, hi = lo.astype(np.int8), hi.astype(np.int8)
        rows = np.arange(n)[:, None]
        # Empty boxes stay empty: forcing must not move an empty side onto the other.
        empty = (lo > hi).any(1)
        for _ in range(2 * len(c.linear) + 1):
            changed = False
            for cols, coef, a, b in c.linear:
                L, H = lo[:, cols], hi[:, cols]
                pos = coef > 0
                m = np.where(pos, coef * L, coef * H).sum(1)
                M = np.where(pos, coef * H, coef * L).sum(1)
                fmin = (m == b) & (m < M) & ~empty
                fmax = (M == a) & (m < M) & ~empty
                if fmin.any() or fmax.any():
                    changed = True
                    # Minimising endpoint: lo for positive coefficients, hi for negative ones.
                    at_lo = np.where(fmin[:, None], pos, ~pos)
                    force = (fmin | fmax)[:, None]
                    new_lo = np.where(force & ~at_lo, H, L)
                    new_hi = np.where(force & at_lo, L, H)
                    lo[rows, cols] = new_lo
                    hi[rows, cols] = new_hi
            if not changed:
                break
        unsat = empty | (lo > hi).any(1)
        active, exact, ranges = [], [], []
        for cols, coef, a, b in c.linear:
            L, H = lo[:, cols], hi[:, cols]
            pos = coef > 0
            m = np.where(pos, coef * L, coef * H).sum(1)
            M = np.where(pos, coef * H, coef * L).sum(1)
            unsat |= (M < a) | (m > b)
            contiguous = bool(np.all(np.abs(coef) == 1))
            active.append(~((m >= a) & (M <= b)))
            exact.append(np.full(n, True) if contiguous else _hits(m, M, a, b))
            ranges.append((m, M))
        tlo, thi, _, _ = self._tables
        for chains, a, b in c.moving:
            code = self._codes(chains, lo, hi)
            m, M = tlo[code].sum(1), thi[code].sum(1)
            unsat |= (M < a) | (m > b)
            act = ~((m >= a) & (M <= b))
            ex = _hits(m, M, a, b)
            # Not every count between min and max is achievable (a position with
            # free middle frame and equal fixed ends gives 0 or 2): decide the rest
            # on the exact set of achievable counts.
            need = np.flatnonzero(act & ~ex & ~unsat)
            if need.size:
                reach = self._reach(code[need])
                top = reach.shape[1] - 1
                lo_i, hi_i = int(max(a, 0)), int(min(b, top))
                ex[need] = reach[:, lo_i : hi_i + 1].any(1) if lo_i <= hi_i else False
                unsat[need] |= ~ex[need]
            active.append(act)
            exact.append(ex)
            ranges.append((m, M, code))  # the codes again for the witnesses (_build)
        for a in c.mixed:
            m_unsat, act, ex, corner = self._mixed(a, lo, hi)
            unsat |= m_unsat
            active.append(act)
            exact.append(ex)
            ranges.append(corner)
        ok = ~unsat
        for act, ex in zip(active, exact, strict=True):
            ok &= ~act | ex
        for i, j, shared in c.overlaps:
            free = (lo[:, shared] < hi[:, shared]).any(1)
            ok &= ~(active[i] & active[j] & free)
        if c.opaque:
            ok[:] = False
        status = np.where(unsat, UNSAT, np.where(ok, SAT, UNKNOWN)).astype(np.int8)
        return status, lo, hi, active, ranges

    def _mixed(self, a: _MixedAtom, lo, hi):
        """``(unsat, active, exact, corner)`` of a mixed atom over each row's box.

        The atom's range over a box is exact: every term depends on its own
        variables, and its minimum and maximum are attained at corners (box
        ends are float32 values or integers; moving counts at their table
        patterns). The sums are computed in float64 with a rigorous error
        bound and, where that leaves the comparison with the bound open,
        again exactly in rationals. An inequality is then SAT on its own iff
        its minimum satisfies it (at the minimising corner, ``corner``); an
        equality is refuted when the bound is outside the range, or outside
        the lattice that float32 values of the box generate (a sum of float32
        values is a multiple of their smallest spacing), and otherwise left
        open.
        """
        tlo, thi, _, _ = self._tables
        L, H = lo[:, a.cols], hi[:, a.cols]
        pos = a.coefs_f > 0
        vmin, vmax = np.where(pos, L, H), np.where(pos, H, L)
        tmin = [a.coefs_f * vmin]
        tmax = [a.coefs_f * vmax]
        counts = []
        for _, cf, chains in a.moving:
            code = self._codes(chains, lo, hi)
            cmin, cmax = tlo[code].sum(1), thi[code].sum(1)
            counts.append((code, cmin, cmax))
            lo_c, hi_c = (cmin, cmax) if cf > 0 else (cmax, cmin)
            tmin.append((cf * lo_c)[:, None])
            tmax.append((cf * hi_c)[:, None])
        Tmin, Tmax = np.concatenate(tmin, axis=1), np.concatenate(tmax, axis=1)
        # |fl(sum c*x) - sum c*x| <= (n + 2) * 2**-53 * sum |c*x| (c rounded once, each
        # product and addition once), plus the bound's own rounding; doubled for margin.
        k = (a.n_terms + 4) * 2.0**-52

        def sign(T, ends, mov_ends):
            est = T.sum(1)
            err = k * (np.abs(T).sum(1) + abs(a.bound_f)) + 2.0**-1000
            out = np.sign(est - a.bound_f).astype(np.int64)
            # Rows with an infinite end are empty boxes (a bound beyond the float32 range),
            # already UNSAT: nothing to compute exactly there.
            finite = np.isfinite(T).all(1)
            unsure = np.flatnonzero((np.abs(est - a.bound_f) <= err) & finite)
            for r in unsure.tolist():
                q = sum(
                    (
                        c * Fraction(float(x))
                        for c, x in zip(a.coefs, ends[r].tolist(), strict=True)
                    ),
                    Fraction(0),
                )
                q += sum(
                    (c * int(me[r]) for (c, _, _), me in zip(a.moving, mov_ends, strict=True)),
                    Fraction(0),
                )
                out[r] = (q > a.bound) - (q < a.bound)
            return out

        mov_min = [
            cmin if c > 0 else cmax
            for (c, _, _), (_, cmin, cmax) in zip(a.moving, counts, strict=True)
        ]
        mov_max = [
            cmax if c > 0 else cmin
            for (c, _, _), (_, cmin, cmax) in zip(a.moving, counts, strict=True)
        ]
        s_min = sign(Tmin, vmin, mov_min)
        s_max = sign(Tmax, vmax, mov_max)
        if a.op == "<=":
            unsat, active = s_min > 0, s_max > 0
        elif a.op == "<":
            unsat, active = s_min >= 0, s_max >= 0
        else:
            unsat = (s_min > 0) | (s_max < 0)
            active = ~((s_min == 0) & (s_max == 0))
            open_ = np.flatnonzero(~unsat & active & np.isfinite(L).all(1) & np.isfinite(H).all(1))
            if open_.size:
                unsat[open_] = ~self._on_lattice(a, L[open_], H[open_])
        exact = ~unsat if a.op != "==" else ~active
        return unsat, active, exact, (vmin, *(c[0] for c in counts))

    def _on_lattice(self, a: _MixedAtom, L, H) -> np.ndarray:
        """Per row: can the sum equal the bound, given that each real feature is a
        multiple of the smallest float32 spacing in its box (integers: of 1)?"""
        real = np.array(
            [self.schema.features[int(v)].kind == "real" for v in a.vars],
            dtype=bool,
        )
        # The smallest spacing of float32 values in [l, h]: 2**-149 if the box holds 0,
        # else the spacing at the end nearest to 0 (values further out are multiples).
        near = np.where((L <= 0) & (H >= 0), 0.0, np.minimum(np.abs(L), np.abs(H)))
        spacing = np.spacing(near.astype(np.float32)).astype(np.float64)
        spacing = np.where(real[None, :], np.maximum(spacing, 2.0**-149), 1.0)
        exps = np.round(np.log2(spacing)).astype(np.int64)
        out = np.ones(L.shape[0], dtype=bool)
        cache: dict = {}
        for r, key in enumerate(map(tuple, exps.tolist())):
            if key not in cache:
                gens = [c * Fraction(2) ** e for c, e in zip(a.coefs, key, strict=True)]
                gens += [c for c, _, _ in a.moving]
                cache[key] = _multiple(a.bound, gens)
            out[r] = cache[key]
        return out

    def _reach(self, code, *, layers: bool = False):
        """Achievable totals of a moving count, per row: bool array ``(rows, max + 1)``.

        A subset-sum over grid positions of their achievable change counts.
        With ``layers=True`` return every prefix's array, for backtracking.
        """
        sets = self._sets[code]
        n_rows, n_pos = code.shape
        top = (self.n_frames - 1) * n_pos
        A = np.zeros((n_rows, top + 1), dtype=bool)
        A[:, 0] = True
        out = [A]
        for p in range(n_pos):
            new = np.zeros_like(A)
            for d in range(self.n_frames):
                has = ((sets[:, p] >> d) & 1).astype(bool)
                if has.any():
                    new[has, d:] |= A[has, : top + 1 - d]
            A = new
            if layers:
                out.append(A)
        return out if layers else A

    def _moving_patterns(self, code, a, b):
        """Bits ``(rows, n_pos, n_frames)`` giving each row a total in ``[a, b]`` (vectorised)."""
        layers = self._reach(code, layers=True)
        final = layers[-1]
        top = final.shape[1] - 1
        window = np.zeros(top + 1, dtype=bool)
        window[int(max(a, 0)) : int(min(b, top)) + 1] = True
        target = np.argmax(final & window, axis=1)  # smallest achievable total in [a, b]
        rows = np.arange(code.shape[0])
        bits = np.zeros((*code.shape, self.n_frames), dtype=np.int64)
        sets = self._sets[code]
        for p in range(code.shape[1] - 1, -1, -1):
            chosen = np.full(rows.size, -1)
            for d in range(self.n_frames):
                ok = (chosen < 0) & ((sets[:, p] >> d) & 1).astype(bool) & (target >= d)
                ok[ok] = layers[p][rows[ok], target[ok] - d]
                chosen[ok] = d
            bits[:, p] = self._arg_by[code[:, p], chosen]
            target = target - chosen
        return bits

    def _codes(self, chains, lo, hi):
        # Per frame: 0 or 1 when fixed, 2 when free (binary cells only; an empty side,
        # lo > hi, also reads 2: such rows are UNSAT already).
        # Frame by frame, in float64 (small integers, exact): no (rows, positions, frames)
        # temporaries.
        code = None
        for f in range(chains.shape[1]):
            lv = lo[:, chains[:, f]]
            term = np.where(lv == hi[:, chains[:, f]], lv, 2) * float(3**f)
            code = term if code is None else code + term
        return code.astype(np.int64)

    def decide_split(self, LO: np.ndarray, HI: np.ndarray, *, max_boxes: int = 64, rows=None):
        """:meth:`decide` with witnesses, then case splits on the boxes left UNKNOWN.

        A box that stays UNKNOWN is split on its first free variable of
        :attr:`split_vars` (``x = lo`` versus ``x >= lo + 1``; both integral);
        it is SAT when a part is SAT and UNSAT when every part is, which is
        exact. A box whose parts exceed ``max_boxes`` or run out of split
        variables stays UNKNOWN (for z3).

        Returns ``(status, witnesses, n_split)``, witnesses in row order of the
        SAT rows, ``n_split`` the number of rows decided by splitting. ``rows``
        as for :meth:`decide`.
        """
        status, W = self.decide(LO, HI, witnesses=True, rows=rows)
        unknown = np.flatnonzero(status == UNKNOWN)
        if not unknown.size or not self.split_vars.size:
            return status, W, 0
        if rows is not None:  # the few boxes left open: copies from here on
            LO, HI = LO[rows], HI[rows]
        found = dict(zip(np.flatnonzero(status == SAT).tolist(), W, strict=True))
        cand = self.split_vars
        n_split = 0
        chunk = max(1, BLOCK // max_boxes)
        for start in range(0, unknown.size, chunk):
            owners = unknown[start : start + chunk]
            pending = {int(o): 1 for o in owners}
            used = dict(pending)
            failed: set[int] = set()
            lo, hi, own = LO[owners].copy(), HI[owners].copy(), owners.copy()
            while own.size:
                free = lo[:, cand] < hi[:, cand]
                budget = np.array([used[int(o)] < max_boxes for o in own], dtype=bool)
                ok = free.any(1) & budget
                failed.update(own[~ok].tolist())
                lo, hi, own, free = lo[ok], hi[ok], own[ok], free[ok]
                if not own.size:
                    break
                j = cand[np.argmax(free, axis=1)]
                r = np.arange(own.size)
                lo_a, hi_a = lo.copy(), hi.copy()
                hi_a[r, j] = lo[r, j]
                lo_b, hi_b = lo, hi.copy()
                lo_b = lo_b.copy()
                lo_b[r, j] = lo[r, j] + 1
                lo, hi = np.concatenate([lo_a, lo_b]), np.concatenate([hi_a, hi_b])
                own = np.concatenate([own, own])
                for o in own[: own.size // 2].tolist():
                    pending[o] += 1
                    used[o] += 1
                st, Wc = self.decide(lo, hi, witnesses=True)
                for row, w in zip(np.flatnonzero(st == SAT).tolist(), Wc, strict=True):
                    found.setdefault(int(own[row]), w)
                for o in own[st == UNSAT].tolist():
                    pending[o] -= 1
                keep = (st == UNKNOWN) & np.array(
                    [int(o) not in found and int(o) not in failed for o in own], dtype=bool
                )
                lo, hi, own = lo[keep], hi[keep], own[keep]
            for o in owners.tolist():
                if o in found:
                    status[o] = SAT
                elif o not in failed and pending[o] == 0:
                    status[o] = UNSAT
                else:
                    continue
                n_split += 1
        sat_rows = np.flatnonzero(status == SAT)
        W = np.array([found[i] for i in sat_rows.tolist()]).reshape(sat_rows.size, LO.shape[1])
        return status, W, n_split

    # -- witnesses
    def _build(self, c: _Conjunct, lo, hi, active, ranges) -> np.ndarray:
        """Witness values on the conjunct's support for rows it decided SAT (vectorised).

        Each active atom gets values on its own variables (they are disjoint
        where free, see the module docstring); everything else stays at the
        tightened box's lower corner.
        """
        v = lo.copy()
        k = 0
        for cols, coef, a, b in c.linear:
            m = ranges[k][0]
            act = active[k]
            pos = coef > 0
            # float64: H - L below would wrap around in int8 (boxes of small integers).
            L, H = lo[:, cols].astype(np.float64), hi[:, cols].astype(np.float64)
            vals = np.where(pos, L, H)  # the minimising corner
            if np.all(np.abs(coef) == 1):
                # Unit coefficients: walk up from the minimum to max(a, m), one variable at a time.
                delta = np.maximum(a, m) - m
                for t in range(cols.size):
                    step = np.minimum(delta, H[:, t] - L[:, t])
                    vals[:, t] += step if pos[t] else -step
                    delta = delta - step
            else:
                at_min = (a <= m) & (m <= b)
                vals = np.where(at_min[:, None], vals, np.where(pos, H, L))
            v[:, cols] = np.where(act[:, None], vals, v[:, cols])
            k += 1
        _, _, arg_lo, arg_hi = self._tables
        for chains, a, b in c.moving:
            m, M, code = ranges[k]
            act = np.flatnonzero(active[k])
            m, M, code = m[act], M[act], code[act]
            at_min = (a <= m) & (m <= b)
            bits = arg_lo[code]
            if not at_min.all():
                bits[~at_min] = arg_hi[code[~at_min]]
            # Neither end is inside [a, b]: an inner total, found by backtracking.
            inner = np.flatnonzero(~at_min & ~((a <= M) & (M <= b)))
            if inner.size:
                bits[inner] = self._moving_patterns(code[inner], a, b)
            v[act[:, None, None], chains] = bits  # active rows only
            k += 1
        for a in c.mixed:
            # An active inequality, claimed SAT: its minimising corner.
            vmin, *codes = ranges[k]
            act = active[k]
            v[:, a.cols] = np.where(act[:, None], vmin, v[:, a.cols])
            for (coef, _, chains), code in zip(a.moving, codes, strict=True):
                bits = (arg_lo if coef > 0 else arg_hi)[code]
                rows = np.arange(v.shape[0])[:, None, None]
                v[rows, chains] = np.where(act[:, None, None], bits, v[rows, chains])
            k += 1
        return v

    def witness(self, LO_row: np.ndarray, HI_row: np.ndarray) -> np.ndarray | None:
        """A state in one box satisfying the condition, or None if intervals do not find one."""
        status, W = self.decide(LO_row[None, :], HI_row[None, :], witnesses=True)
        return W[0] if status[0] == SAT else None


def _multiple(q: Fraction, gens: list) -> bool:
    """Is ``q`` an integer combination of the rationals ``gens``?"""
    gens = [g for g in gens if g != 0]
    if not gens:
        return q == 0
    den = math.lcm(*(g.denominator for g in gens), q.denominator)
    g = math.gcd(*(int(x * den) for x in gens))
    return int(q * den) % g == 0


def _hits(m, M, a, b):
    return ((a <= m) & (m <= b)) | ((a <= M) & (M <= b))


def _literal(c: E.BoolExpr, schema) -> _Atom:
    """The atom of a DNF literal: a comparison or a constant."""
    match c:
        case E.Cmp():
            return _atom(c, schema)
        case E.BoolConst(value):
            return _Atom("true" if value else "false")
    raise E.unknown_node(c)
