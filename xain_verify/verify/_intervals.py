"""Vectorised interval (box) reasoning over all leaves of a tree at once: the Program.

The condition is lowered to a disjunction of conjunctions of atoms
(:mod:`._lowering`, DNF capped at :data:`MAX_DISJUNCTS`). An atom is one of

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
(:func:`._splits.decide_split`): SAT if a part is, UNSAT if all parts are.
Anything still UNKNOWN goes to z3. Every SAT claim comes with a witness
built from the same box (:meth:`Program.witness`), which the engine replays.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from . import lang
from ._lowering import (
    MAX_DISJUNCTS,
    Atom,
    BoundAtom,
    ConstAtom,
    LinearAtom,
    MixedAtom,
    MovingAtom,
    OpaqueAtom,
    TooManyDisjuncts,
    dnf,
    literal,
    nnf,
)
from ._moving import frame_codes, moving_tables, patterns, reach
from ._splits import decide_split
from ._status import BLOCK, SAT, UNKNOWN, UNSAT

__all__ = ["MAX_DISJUNCTS", "SAT", "UNKNOWN", "UNSAT", "Program"]

# ----------------------------------------------------------------------------- programs


class _MixedColumns:
    """A :class:`MixedAtom` in local column numbers, with float64 copies of its constants."""

    def __init__(self, a: MixedAtom, local: dict) -> None:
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

    def __init__(self, atoms: list[Atom], n_features: int) -> None:
        self.integral = False  # set by Program: every support feature integral
        self.opaque = any(isinstance(a, OpaqueAtom) for a in atoms)
        self.false = any(a == ConstAtom(False) for a in atoms)
        support = set()
        for a in atoms:
            match a:
                case BoundAtom():
                    support.add(a.var)
                case LinearAtom():
                    support.update(a.vars)
                case MovingAtom():
                    for chain in a.chains:
                        support.update(chain)
                case MixedAtom():
                    support.update(a.vars)
                    for _, chains in a.terms:
                        for chain in chains:
                            support.update(chain)
        self.support = np.array(sorted(support), dtype=np.int64)
        local = {int(v): k for k, v in enumerate(self.support)}
        self.blo = np.full(len(local), -np.inf)
        self.bhi = np.full(len(local), np.inf)
        for a in atoms:
            if isinstance(a, BoundAtom):
                k = local[a.var]
                self.blo[k] = max(self.blo[k], a.lo)
                self.bhi[k] = min(self.bhi[k], a.hi)
        self.linear = [
            (np.array([local[v] for v in a.vars]), np.array(a.coefs, dtype=np.float64), a.lo, a.hi)
            for a in atoms
            if isinstance(a, LinearAtom)
        ]
        self.moving = [
            (np.array([[local[v] for v in ch] for ch in a.chains], dtype=np.int64), a.lo, a.hi)
            for a in atoms
            if isinstance(a, MovingAtom)
        ]
        self.mixed = [_MixedColumns(a, local) for a in atoms if isinstance(a, MixedAtom)]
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
        self._tables = moving_tables(self.n_frames)
        try:
            disjuncts = dnf(nnf(condition))
        except TooManyDisjuncts:
            self.decidable = False
            self.conjuncts = []
            self._disjuncts = []
            self.split_vars = np.empty(0, dtype=np.int64)
            return
        self.decidable = True
        self._disjuncts = disjuncts
        conj = [
            _Conjunct(
                [literal(c, schema) for c in d],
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
                [literal(c, self.schema) for c in d],
                self.schema.n_features,
            ).false
        ]
        vars_ = [lang.variables(c) for c in literals]
        in_z3 = [isinstance(literal(c, self.schema), OpaqueAtom) for c in literals]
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
        return lang.And(tuple(rest)), lang.And(tuple(z3_part))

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
                # The box's centre elsewhere (features no conjunct reads).
                W = self.centre(LO[block[sat]], HI[block[sat]])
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
            code = frame_codes(chains, lo, hi)
            m, M = tlo[code].sum(1), thi[code].sum(1)
            unsat |= (M < a) | (m > b)
            act = ~((m >= a) & (M <= b))
            ex = _hits(m, M, a, b)
            # Not every count between min and max is achievable (a position with
            # free middle frame and equal fixed ends gives 0 or 2): decide the rest
            # on the exact set of achievable counts.
            need = np.flatnonzero(act & ~ex & ~unsat)
            if need.size:
                reach_ = reach(code[need], self.n_frames)
                top = reach_.shape[1] - 1
                lo_i, hi_i = int(max(a, 0)), int(min(b, top))
                ex[need] = reach_[:, lo_i : hi_i + 1].any(1) if lo_i <= hi_i else False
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

    def _mixed(self, a: _MixedColumns, lo, hi):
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
            code = frame_codes(chains, lo, hi)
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

    def _on_lattice(self, a: _MixedColumns, L, H) -> np.ndarray:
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

    def decide_split(self, LO: np.ndarray, HI: np.ndarray, *, max_boxes: int = 64, rows=None):
        """:meth:`decide` with witnesses and case splits: see :func:`._splits.decide_split`."""
        return decide_split(self, LO, HI, max_boxes=max_boxes, rows=rows)

    # -- witnesses
    def centre(self, lo: np.ndarray, hi: np.ndarray, cols=None) -> np.ndarray:
        """The centre of each box ``lo..hi`` (rows; ``cols``: the features of the
        columns, all by default) as a state of the box: float32 nearest the
        midpoint on real features, the integer below it on integral ones.

        Witnesses sit there, not at a corner, where the region allows: a state
        well inside the leaf's box and the condition's bounds, away from the
        domain's edges and the thresholds (a corner is the edge of some test,
        e.g. ``goal_dist`` just above the ``assume``'s 0.3). Box ends are
        float32 values or integers, so the rounded centre stays in the box; a
        box with an infinite end keeps its finite end (or 0 if both are).
        """
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        integral = np.asarray(self.schema.integral, dtype=bool)
        integral = integral if cols is None else integral[np.asarray(cols)]
        with np.errstate(invalid="ignore", over="ignore"):
            mid = lo / 2 + hi / 2  # no overflow at FLT_MAX-sized ends
        mid = np.where(np.isfinite(lo) & ~np.isfinite(hi), lo, mid)
        mid = np.where(np.isfinite(hi) & ~np.isfinite(lo), hi, mid)
        mid = np.where(~np.isfinite(lo) & ~np.isfinite(hi), 0.0, mid)
        out = np.where(integral, np.floor(mid), mid.astype(np.float32).astype(np.float64))
        # Rounding to nearest stays inside [lo, hi] (float32 ends); clip keeps that explicit.
        return np.minimum(np.maximum(out, lo), hi)

    def _build(self, c: _Conjunct, lo, hi, active, ranges) -> np.ndarray:
        """Witness values on the conjunct's support for rows it decided SAT (vectorised).

        Each active atom gets values on its own variables (they are disjoint
        where free, see the module docstring); everything else sits at the
        tightened box's centre (:meth:`centre`): every value of that box
        satisfies the atoms that are not active.
        """
        v = self.centre(lo, hi, c.support).astype(lo.dtype)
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
                bits[inner] = patterns(code[inner], self.n_frames, a, b)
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
