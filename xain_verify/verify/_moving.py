"""Moving counts over occupancy frames: per-chain tables and exact achievable totals.

A grid position is, per frame, fixed 0 (code 0), fixed 1 (code 1) or free
(code 2); its chain's code is ``sum(code_f * 3**f)``. The tables give each
code's minimum and maximum number of changes between consecutive frames and
the bit patterns attaining them; :func:`reach` the exact set of totals a box
allows (a subset-sum over positions), :func:`patterns` bits attaining one.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

__all__ = ["frame_codes", "moving_sets", "moving_tables", "patterns", "reach"]


def _frozen(*arrays):
    for a in arrays:
        a.flags.writeable = False
    return arrays


@functools.cache  # a pure function of the frame count, and every Program needs it
def moving_tables(n_frames: int):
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
def moving_sets(n_frames: int):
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


def reach(code, n_frames: int, *, layers: bool = False):
    """Achievable totals of a moving count, per row: bool array ``(rows, max + 1)``.

    A subset-sum over grid positions of their achievable change counts.
    With ``layers=True`` return every prefix's array, for backtracking.
    """
    sets = moving_sets(n_frames)[0][code]
    n_rows, n_pos = code.shape
    top = (n_frames - 1) * n_pos
    A = np.zeros((n_rows, top + 1), dtype=bool)
    A[:, 0] = True
    out = [A]
    for p in range(n_pos):
        new = np.zeros_like(A)
        for d in range(n_frames):
            has = ((sets[:, p] >> d) & 1).astype(bool)
            if has.any():
                new[has, d:] |= A[has, : top + 1 - d]
        A = new
        if layers:
            out.append(A)
    return out if layers else A


def patterns(code, n_frames: int, a, b):
    """Bits ``(rows, n_pos, n_frames)`` giving each row a total in ``[a, b]`` (vectorised)."""
    layers = reach(code, n_frames, layers=True)
    final = layers[-1]
    top = final.shape[1] - 1
    window = np.zeros(top + 1, dtype=bool)
    window[int(max(a, 0)) : int(min(b, top)) + 1] = True
    target = np.argmax(final & window, axis=1)  # smallest achievable total in [a, b]
    rows = np.arange(code.shape[0])
    bits = np.zeros((*code.shape, n_frames), dtype=np.int64)
    all_sets, arg_by = moving_sets(n_frames)
    sets = all_sets[code]
    for p in range(code.shape[1] - 1, -1, -1):
        chosen = np.full(rows.size, -1)
        for d in range(n_frames):
            ok = (chosen < 0) & ((sets[:, p] >> d) & 1).astype(bool) & (target >= d)
            ok[ok] = layers[p][rows[ok], target[ok] - d]
            chosen[ok] = d
        bits[:, p] = arg_by[code[:, p], chosen]
        target = target - chosen
    return bits


def frame_codes(chains, lo, hi):
    """Per row and chain: the chain's code over the box ``[lo, hi]``."""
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
