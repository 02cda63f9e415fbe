"""Case splits on boxes the interval decision leaves UNKNOWN (exact, budgeted)."""

from __future__ import annotations

import numpy as np

from ._status import BLOCK, SAT, UNKNOWN, UNSAT

__all__ = ["decide_split"]


def decide_split(program, LO: np.ndarray, HI: np.ndarray, *, max_boxes: int = 64, rows=None):
    """:meth:`Program.decide` with witnesses, then case splits on the boxes left UNKNOWN.

    A box that stays UNKNOWN is split on its first free variable of
    :attr:`Program.split_vars` (``x = lo`` versus ``x >= lo + 1``; both integral);
    it is SAT when a part is SAT and UNSAT when every part is, which is
    exact. A box whose parts exceed ``max_boxes`` or run out of split
    variables stays UNKNOWN (for z3).

    Returns ``(status, witnesses, n_split)``, witnesses in row order of the
    SAT rows, ``n_split`` the number of rows decided by splitting. ``rows``
    as for :meth:`Program.decide`.
    """
    status, W = program.decide(LO, HI, witnesses=True, rows=rows)
    unknown = np.flatnonzero(status == UNKNOWN)
    if not unknown.size or not program.split_vars.size:
        return status, W, 0
    if rows is not None:  # the few boxes left open: copies from here on
        LO, HI = LO[rows], HI[rows]
    found = dict(zip(np.flatnonzero(status == SAT).tolist(), W, strict=True))
    cand = program.split_vars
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
            st, Wc = program.decide(lo, hi, witnesses=True)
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
