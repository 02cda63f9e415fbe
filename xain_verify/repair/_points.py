"""Axis-aligned tests that decide a condition's atoms, and the box arithmetic of splitting.

A repair subtree may only test one feature against a float32 constant (a tree
node). :func:`split_points` lists the tests that decide a condition's atoms
exactly; the rest of this module cuts boxes on them, vectorised over the
parts of one round.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .. import _float32
from ..verify import lang
from ..verify.engine import UNKNOWN, Program
from ..verify.lang import MIRROR as _FLIP

#: A count or moving term over more cells than this is not split on.
MAX_ATOM_CELLS = 8
#: An any/none/all term (a chain of one test per cell) is split on up to this many cells.
MAX_CHAIN_CELLS = 32


def _linear(ir):
    """``(coefficients by feature, constant)`` of a linear IR term without moving(), or None."""
    form = lang.linear_form(ir)
    return None if form is None or form.moving else (form.coeffs, form.const)


def _thresholds(schema, f: int, b: Fraction, op: str) -> list[float]:
    """The float32-exact threshold(s) ``t`` with ``x <= t`` iff ``x op b`` (or its negation)."""
    kind = schema.features[f].kind
    if kind == "binary":
        return [0.5]
    if kind == "int":
        at = {"<=": [math.floor(b) + 0.5], "<": [math.ceil(b) - 0.5]}
    else:
        at = {"<=": [_float32.floor(b)], "<": [_float32.below(b)]}
    at[">"], at[">="] = at["<="], at["<"]
    at["=="] = at["!="] = list(dict.fromkeys(at["<"] + at["<="]))
    return at[op]


def _is_any_none_all(coef: dict, k: Fraction, op: str) -> bool:
    """Whether ``sum(coef * x) + k op 0`` over binary cells is any/none/all (a chain of tests)."""
    signs = set(coef.values())
    if signs not in ({Fraction(1)}, {Fraction(-1)}):
        return False
    n = len(coef)
    sign = next(iter(signs))
    # sum op' b, with the sum of the cells (0..n) on the left.
    b, op = -k / sign, op if sign > 0 else _FLIP[op]
    at = {"<=": [math.floor(b) + 0.5], "<": [math.ceil(b) - 0.5]}
    at[">"], at[">="] = at["<="], at["<"]
    at["=="] = at["!="] = at["<"] + at["<="]
    return all(t in (0.5, n - 0.5) or t < 0 or t > n for t in at[op])


def split_points(ir, schema) -> list[tuple[int, float]]:
    """Axis-aligned tests ``(feature, float32 threshold)`` that decide the atoms of ``ir``.

    Single-feature comparisons (also under ``abs``) give their boundary;
    comparisons of a sum of at most :data:`MAX_ATOM_CELLS` binary cells, and
    ``moving`` terms over as few cells, give a test per cell. Anything else
    (many cells, several real features) gives none: it is decided over the box.
    """
    out: list[tuple[int, float]] = []

    def bound(f, a, k, op, c):
        # a * x + k  op  c, as thresholds on x.
        out.extend((f, t) for t in _thresholds(schema, f, (c - k) / a, op if a > 0 else _FLIP[op]))

    def cmp(c):
        for side, other, op in ((c.left, c.right, c.op), (c.right, c.left, _FLIP[c.op])):
            if isinstance(side, lang.Abs):
                lin, k = _linear(side.operand), _linear(other)
                if lin is not None and k is not None and len(lin[0]) == 1 and not k[0]:
                    # |y| op c: y op c, and y (flipped op) -c.
                    ((f, a),) = lin[0].items()
                    bound(f, a, lin[1], op, k[1])
                    bound(f, a, lin[1], _FLIP[op], -k[1])
                return
        if isinstance(c.left, lang.Moving) or isinstance(c.right, lang.Moving):
            mov = c.left if isinstance(c.left, lang.Moving) else c.right
            cells = [v for chain in mov.chains for v in chain]
            if len(cells) <= MAX_ATOM_CELLS:
                out.extend((v, 0.5) for v in cells)
            return
        a, b = _linear(c.left), _linear(c.right)
        if a is None or b is None:
            return
        coef = dict(a[0])
        for k, v in b[0].items():
            coef[k] = coef.get(k, 0) - v
        coef = {k: v for k, v in coef.items() if v != 0}
        if len(coef) == 1:
            ((f, v),) = coef.items()
            bound(f, v, a[1] - b[1], c.op, Fraction(0))
        elif all(schema.features[f].kind == "binary" for f in coef) and (
            len(coef) <= MAX_ATOM_CELLS
            or (len(coef) <= MAX_CHAIN_CELLS and _is_any_none_all(coef, a[1] - b[1], c.op))
        ):
            out.extend((f, 0.5) for f in coef)

    def walk(n):
        match n:
            case lang.Cmp():
                cmp(n)
            case lang.And(values=vs) | lang.Or(values=vs):
                for v in vs:
                    walk(v)
            case lang.Not(operand=o):
                walk(o)

    walk(ir)
    return list(dict.fromkeys(out))


def _status(prog: Program, lo, hi, *, witnesses: bool = False, rows=None):
    """UNSAT/SAT/UNKNOWN per box; case splits (and witnesses) only where needed.

    With ``rows``, the boxes ``lo[rows]``, ``hi[rows]``, read column by column
    (the program reads only its own features: no copy of whole rows).
    """
    if witnesses:
        st, W, _ = prog.decide_split(lo, hi, rows=rows)
        return st, W
    st = prog.decide(lo, hi, rows=rows)
    open_ = np.flatnonzero(st == UNKNOWN)
    if open_.size:
        at = open_ if rows is None else np.asarray(rows)[open_]
        st[open_] = prog.decide_split(lo, hi, rows=at)[0]
    return st, None


def _representative(schema, lo, hi) -> np.ndarray:
    """Free integral features at their lower bound (free cells empty), reals at the midpoint
    (of a box, or of each row of a batch of boxes)."""
    x = lo.copy()
    real = ~np.asarray(schema.integral, dtype=bool)
    mid = (lo[..., real] + hi[..., real]) / 2
    x[..., real] = np.clip(mid.astype(np.float32).astype(np.float64), lo[..., real], hi[..., real])
    return x.astype(np.float32).astype(np.float64)


def _split_boxes(schema, lo, hi, cuts) -> None:
    """Give each ``(row, f, t, left, right)`` of ``cuts`` the two halves of box ``row``
    cut by the test ``x[f] <= t`` (an integral feature at integers, a real one at the
    next float32 above ``t``), in one pass over the batch."""
    rows = np.array([c[0] for c in cuts], dtype=np.int64)
    f = np.array([c[1] for c in cuts], dtype=np.int64)
    t = np.array([c[2] for c in cuts], dtype=np.float64)
    integral = np.asarray(schema.integral, dtype=bool)[f]
    ft = np.floor(t)
    up = np.nextafter(t.astype(np.float32), np.float32(np.inf)).astype(np.float64)
    k = np.arange(rows.size)
    lo_l, hi_l, lo_r, hi_r = lo[rows], hi[rows], lo[rows], hi[rows]
    hi_l[k, f] = np.where(integral, ft, t)
    lo_r[k, f] = np.where(integral, ft + 1, up)
    for i, (_, _, _, left, right) in enumerate(cuts):
        left.lo, left.hi, right.lo, right.hi = lo_l[i], hi_l[i], lo_r[i], hi_r[i]


def _first_splits(points, lo, hi, schema, rows=None) -> np.ndarray:
    """Per box (rows of ``lo``/``hi``, or those of ``rows``): the index of the first of
    ``points`` that cuts it into two non-empty parts (an integral feature between two
    integers), or -1."""
    n = lo.shape[0] if rows is None else len(rows)
    if not points or n == 0:
        return np.full(n, -1, dtype=np.int64)
    f = np.array([f for f, _ in points], dtype=np.int64)
    t = np.array([t for _, t in points], dtype=np.float64)
    ft = np.floor(t)
    if rows is None:
        A, B = lo[:, f], hi[:, f]
    else:
        A, B = lo[np.ix_(rows, f)], hi[np.ix_(rows, f)]
    cuts = np.where(
        np.asarray(schema.integral, dtype=bool)[f], (A <= ft) & (ft + 1 <= B), (A <= t) & (t < B)
    )
    return np.where(cuts.any(1), np.argmax(cuts, axis=1), -1)


def _moving_chains(ir) -> np.ndarray:
    """Feature indices ``(positions, frames)`` of every moving term in ``ir``."""
    out: list[tuple] = []

    def walk(n):
        match n:
            case lang.Moving(chains=chains):
                out.extend(chains)
            case lang.Cmp(left=left, right=right):
                walk(left)
                walk(right)
            case lang.And(values=vs) | lang.Or(values=vs):
                for v in vs:
                    walk(v)
            case lang.Add(terms=terms):
                for v in terms:
                    walk(v)
            case lang.Not(operand=o) | lang.Abs(operand=o):
                walk(o)

    walk(ir)
    if not out:
        return np.empty((0, 0), dtype=np.int64)
    return np.array(list(dict.fromkeys(out)), dtype=np.int64)


def _chain_splits(chains: np.ndarray, lo, hi, rows=None):
    """Per box (rows of ``lo``/``hi``): a moving term's free cell (its feature, to cut at
    0.5) at a grid position where the box fixes an obstacle, or -1 for none.

    A position whose cell is known occupied in some frame moves iff one of its
    free frames is empty, so splitting on those cells is decisive and cheap
    (two tests per known obstacle), unlike splitting on every cell of
    ``moving_cells``: where a known obstacle moves, the scene is moving where
    it matters and the leaf keeps its own action. Positions known empty are
    not split on (there are many, and an empty cell says little). Vectorised
    over the boxes of one batch: per-part Python here dominated large repairs.
    """
    n = lo.shape[0] if rows is None else len(rows)
    if chains.size == 0 or n == 0:
        return np.full(n, -1, dtype=np.int64)
    at = slice(None) if rows is None else np.asarray(rows)[:, None, None]
    L, H = lo[at, chains], hi[at, chains]  # (boxes, positions, frames)
    free = L < H
    mixed = free.any(2) & ~free.all(2)
    occupied = mixed & ((L == 1) & ~free).any(2)
    has = occupied.any(1)
    k = np.argmax(occupied, axis=1)  # first occupied position per box
    frame = np.argmax(free[np.arange(n), k], axis=1)  # its first free frame
    return np.where(has, chains[k, frame], -1)
