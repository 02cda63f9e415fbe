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

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .. import _float32
from . import _expr as E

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


def _has_abs(n) -> bool:
    t = type(n)
    if t is E.Abs:
        return True
    if t is E.Add:
        return any(_has_abs(s) for s in n.terms)
    if t is E.Mul:
        return _has_abs(n.left) or _has_abs(n.right)
    if t is E.Div:
        return _has_abs(n.left)
    return False


def _neg(n):
    return E.Mul(E.Const(Fraction(-1)), n)


def _nnf(n, negate: bool = False):
    """Negation normal form; abs() at the top of one side of a comparison is expanded."""
    t = type(n)
    if t is E.BoolC:
        return E.BoolC(n.value != negate)
    if t is E.NotB:
        return _nnf(n.operand, not negate)
    if t in (E.And, E.Or):
        flip = (t is E.And) == negate
        return (E.Or if flip else E.And)(tuple(_nnf(v, negate) for v in n.values))
    assert t is E.Cmp
    op = _NEGATE[n.op] if negate else n.op
    left, right = n.left, n.right
    if type(right) is E.Abs and not _has_abs(left):
        left, right, op = right, left, _FLIP[op]
    if type(left) is E.Abs and not _has_abs(right):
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


def _linear(n):
    """``(coeffs, const, moving)`` with moving a list of ``(coef, Moving)``; raises _Opaque."""
    t = type(n)
    if t is E.Const:
        return {}, n.value, []
    if t is E.Var:
        return {n.index: Fraction(1)}, Fraction(0), []
    if t is E.Moving:
        return {}, Fraction(0), [(Fraction(1), n)]
    if t is E.Add:
        coeffs, const, moving = {}, Fraction(0), []
        for s in n.terms:
            c2, k2, m2 = _linear(s)
            for i, v in c2.items():
                coeffs[i] = coeffs.get(i, 0) + v
            const += k2
            moving += m2
        return {i: v for i, v in coeffs.items() if v != 0}, const, moving
    if t in (E.Mul, E.Div):
        if t is E.Div:
            scale, other = 1 / n.divisor, n.left
        else:
            lc, rc = _const(n.left), _const(n.right)
            if lc is None and rc is None:
                raise _Opaque
            scale, other = (lc, n.right) if lc is not None else (rc, n.left)
        c2, k2, m2 = _linear(other)
        return (
            {i: v * scale for i, v in c2.items() if v * scale != 0},
            k2 * scale,
            [(c * scale, m) for c, m in m2 if c * scale != 0],
        )
    raise _Opaque


def _const(n):
    try:
        c, k, m = _linear(n)
    except _Opaque:
        return None
    return k if not c and not m else None


@dataclass
class _Atom:
    kind: str  # "bound", "linear", "moving", "opaque", "true", "false"
    var: int = -1
    lo: float = -math.inf
    hi: float = math.inf
    vars: tuple = ()
    coefs: tuple = ()
    chains: tuple = ()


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
            return _Atom("opaque")
        c, m = moving[0]
        q = -const / c
        r = _int_range(op if c > 0 else _FLIP[op], q)
        if r is None:
            return _Atom("false")
        return _Atom("moving", lo=r[0], hi=r[1], chains=m.chains)
    if len(coeffs) == 1:
        ((i, c),) = coeffs.items()
        q = -const / c
        op = op if c > 0 else _FLIP[op]
        if schema.features[i].kind != "real":
            r = _int_range(op, q)
            if r is None:
                return _Atom("false")
            return _Atom("bound", var=i, lo=r[0], hi=r[1])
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
        return _Atom("opaque")
    scale = math.lcm(*(v.denominator for v in coeffs.values()))
    ints = {i: int(v * scale) for i, v in coeffs.items()}
    q = -const * scale
    r = _int_range(op, q)
    if r is None:
        return _Atom("false")
    order = sorted(ints)
    return _Atom("linear", lo=r[0], hi=r[1], vars=tuple(order), coefs=tuple(ints[i] for i in order))


def _dnf(n) -> list[list]:
    t = type(n)
    if t is E.Or:
        out = []
        for v in n.values:
            out += _dnf(v)
            if len(out) > MAX_DISJUNCTS:
                raise _Opaque
        return out
    if t is E.And:
        out = [[]]
        for v in n.values:
            out = [a + b for a in out for b in _dnf(v)]
            if len(out) > MAX_DISJUNCTS:
                raise _Opaque
        return out
    return [[n]]


# ----------------------------------------------------------------------------- programs


def _moving_tables(n_frames: int):
    """min/max changes and the argmin/argmax bit pattern for every per-frame code.

    Per frame a grid position is fixed 0 (code 0), fixed 1 (code 1) or free
    (code 2); the chain's code is ``sum(code_f * 3**f)``.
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
    return lo, hi, arg_lo, arg_hi


def _moving_sets(n_frames: int):
    """For every per-frame code: the bitmask of achievable change counts, and a
    bit pattern achieving each count (``-1`` rows where it is not achievable)."""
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
    return sets, arg


class _Conjunct:
    """One conjunction of atoms, with its support in local column numbers."""

    def __init__(self, atoms: list[_Atom], n_features: int) -> None:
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
        # Which pairs of (linear + moving) atoms share a variable.
        cols = [set(c.tolist()) for c, *_ in self.linear] + [
            set(ch.ravel().tolist()) for ch, *_ in self.moving
        ]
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
                [_atom(c, schema) if type(c) is E.Cmp else _bool_atom(c) for c in d],
                schema.n_features,
            )
            for d in disjuncts
        ]
        self.conjuncts = [c for c in conj if not c.false]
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
                [_atom(c, self.schema) if type(c) is E.Cmp else _bool_atom(c) for c in d],
                self.schema.n_features,
            ).false
        ]
        kinds = [_atom(c, self.schema).kind if type(c) is E.Cmp else "const" for c in literals]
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
    def decide(self, LO: np.ndarray, HI: np.ndarray, *, witnesses: bool = False):
        """Status (UNSAT, SAT or UNKNOWN) of each row's box, shape ``(n,)``.

        With ``witnesses=True`` also return an array with one state per SAT
        row (in row order): inside the row's box and satisfying the condition.
        """
        n = LO.shape[0]
        if not self.decidable:
            out = np.full(n, UNKNOWN, dtype=np.int8)
            return (out, np.empty((0, LO.shape[1]))) if witnesses else out
        out = np.full(n, UNSAT, dtype=np.int8)
        found = []
        for start in range(0, n, BLOCK):
            sl = slice(start, min(start + BLOCK, n))
            status = np.full(sl.stop - sl.start, UNSAT, dtype=np.int8)
            W = LO[sl].astype(np.float64) if witnesses else None
            for c in self.conjuncts:
                s, lo, hi, active, ranges = self._conjunct(c, LO[sl], HI[sl])
                if witnesses:
                    new = np.flatnonzero((s == SAT) & (status != SAT))
                    if new.size and lo is not None:
                        W[new[:, None], c.support] = self._build(
                            c,
                            lo[new],
                            hi[new],
                            [act[new] for act in active],
                            [(m[new], M[new]) for m, M in ranges],
                        )
                # Any SAT disjunct decides SAT; otherwise any UNKNOWN one leaves it open.
                status = np.where(
                    (status == SAT) | (s == SAT),
                    SAT,
                    np.where((status == UNKNOWN) | (s == UNKNOWN), UNKNOWN, UNSAT),
                ).astype(np.int8)
            out[sl] = status
            if witnesses:
                found.append(W[status == SAT])
        if not witnesses:
            return out
        return out, (np.concatenate(found) if found else np.empty((0, LO.shape[1])))

    def _conjunct(self, c: _Conjunct, LO, HI):
        n = LO.shape[0]
        if c.support.size == 0:
            s = UNKNOWN if c.opaque else SAT
            return np.full(n, s, dtype=np.int8), None, None, [], []
        lo = np.maximum(LO[:, c.support], c.blo)
        hi = np.minimum(HI[:, c.support], c.bhi)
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
            m, M = self._moving_range(chains, lo, hi, tlo, thi)
            unsat |= (M < a) | (m > b)
            act = ~((m >= a) & (M <= b))
            ex = _hits(m, M, a, b)
            # Not every count between min and max is achievable (a position with
            # free middle frame and equal fixed ends gives 0 or 2): decide the rest
            # on the exact set of achievable counts.
            need = np.flatnonzero(act & ~ex & ~unsat)
            if need.size:
                reach = self._reach(self._codes(chains, lo[need], hi[need]))
                top = reach.shape[1] - 1
                lo_i, hi_i = int(max(a, 0)), int(min(b, top))
                ex[need] = reach[:, lo_i : hi_i + 1].any(1) if lo_i <= hi_i else False
                unsat[need] |= ~ex[need]
            active.append(act)
            exact.append(ex)
            ranges.append((m, M))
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

    def _moving_range(self, chains, lo, hi, tlo, thi):
        code = self._codes(chains, lo, hi)
        return tlo[code].sum(1), thi[code].sum(1)

    def _codes(self, chains, lo, hi):
        # Per frame: 0 or 1 when fixed, 2 when free (binary cells only).
        lv = lo[:, chains]
        state = np.where(lv == hi[:, chains], lv, 2).astype(np.int64)
        weights = 3 ** np.arange(chains.shape[1])
        return (state * weights).sum(2)

    def decide_split(self, LO: np.ndarray, HI: np.ndarray, *, max_boxes: int = 64):
        """:meth:`decide` with witnesses, then case splits on the boxes left UNKNOWN.

        A box that stays UNKNOWN is split on its first free variable of
        :attr:`split_vars` (``x = lo`` versus ``x >= lo + 1``; both integral);
        it is SAT when a part is SAT and UNSAT when every part is, which is
        exact. A box whose parts exceed ``max_boxes`` or run out of split
        variables stays UNKNOWN (for z3).

        Returns ``(status, witnesses, n_split)``, witnesses in row order of the
        SAT rows, ``n_split`` the number of rows decided by splitting.
        """
        status, W = self.decide(LO, HI, witnesses=True)
        unknown = np.flatnonzero(status == UNKNOWN)
        if not unknown.size or not self.split_vars.size:
            return status, W, 0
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
            L, H = lo[:, cols], hi[:, cols]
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
            m = ranges[k][0]
            act = active[k]
            M = ranges[k][1]
            code = self._codes(chains, lo, hi)
            at_min = (a <= m) & (m <= b)
            bits = np.where(at_min[:, None, None], arg_lo[code], arg_hi[code])
            # Neither end is inside [a, b]: an inner total, found by backtracking.
            inner = np.flatnonzero(act & ~at_min & ~((a <= M) & (M <= b)))
            if inner.size:
                bits[inner] = self._moving_patterns(code[inner], a, b)
            rows = np.arange(v.shape[0])[:, None, None]
            v[rows, chains] = np.where(act[:, None, None], bits, v[rows, chains])
            k += 1
        return v

    def witness(self, LO_row: np.ndarray, HI_row: np.ndarray) -> np.ndarray | None:
        """A state in one box satisfying the condition, or None if intervals do not find one."""
        status, W = self.decide(LO_row[None, :], HI_row[None, :], witnesses=True)
        return W[0] if status[0] == SAT else None


def _hits(m, M, a, b):
    return ((a <= m) & (m <= b)) | ((a <= M) & (M <= b))


def _bool_atom(c) -> _Atom:
    assert type(c) is E.BoolC
    return _Atom("true" if c.value else "false")
