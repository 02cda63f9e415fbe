"""Condition-box pruning: the leaves a condition's boxes reach, by a top-down walk.

A condition in DNF is a union of conjunctions; each conjunction implies a box
(its single-feature bounds, tightened once by its integer-linear atoms: for
``none(cells)``, ``sum <= 0`` over 0/1 cells puts every cell at 0). A leaf
whose box meets none of these boxes (within the domain) cannot satisfy the
condition: its query is UNSAT without looking at it. The walk goes from the
root and follows a child only while some condition box still meets it, so it
touches only the nodes the boxes reach (Veritas prunes the same way). It runs
vectorised over the (node, box) pairs alive at each depth.

The boxes over-approximate the condition (atoms the walk does not read, such
as ``moving`` or relational sums, only make a box larger than the states
satisfying it), so pruning is exact: every pruned leaf is UNSAT, and every
other leaf is decided as before.
"""

from __future__ import annotations

import weakref

import numpy as np

from .. import _float32

__all__ = ["MAX_BOXES", "condition_boxes", "reached"]

#: Beyond this many disjuncts the walk uses their hull (one box).
MAX_BOXES = 16


def condition_boxes(program, lo: np.ndarray, hi: np.ndarray):
    """Closed boxes ``(LO, HI)`` (shape ``(m, n_features)``) whose union holds every
    state of the domain ``lo..hi`` satisfying ``program``'s condition; None when
    the condition cannot be expanded (no pruning)."""
    if not program.decidable:
        return None
    los, his = [], []
    for c in program.conjuncts:
        blo, bhi = lo.copy(), hi.copy()
        blo[c.support] = np.maximum(blo[c.support], c.blo)
        bhi[c.support] = np.minimum(bhi[c.support], c.bhi)
        for cols, coef, a, b in c.linear:  # one round of bound propagation (integral vars)
            f = c.support[cols]
            tmin = np.where(coef > 0, coef * blo[f], coef * bhi[f])
            tmax = np.where(coef > 0, coef * bhi[f], coef * blo[f])
            rest_min, rest_max = tmin.sum() - tmin, tmax.sum() - tmax
            with np.errstate(invalid="ignore", divide="ignore"):
                up = np.where(coef > 0, (b - rest_min) / coef, (a - rest_max) / coef)
                down = np.where(coef > 0, (a - rest_max) / coef, (b - rest_min) / coef)
            up = np.where(np.isnan(up), np.inf, np.floor(up + 1e-9))
            down = np.where(np.isnan(down), -np.inf, np.ceil(down - 1e-9))
            bhi[f] = np.minimum(bhi[f], up)
            blo[f] = np.maximum(blo[f], down)
        if (blo <= bhi).all():
            los.append(blo)
            his.append(bhi)
    if not los:
        return np.empty((0, lo.size)), np.empty((0, hi.size))
    LO, HI = np.array(los), np.array(his)
    if LO.shape[0] > MAX_BOXES:
        LO, HI = LO.min(0, keepdims=True), HI.max(0, keepdims=True)
    return LO, HI


def reached(tree, LO: np.ndarray, HI: np.ndarray, *, paths=None) -> np.ndarray:
    """Boolean mask over node ids: the nodes whose box meets some box ``LO[k]..HI[k]``.

    Exact: at each node the box's interval on the tested feature is intersected
    with the node's own path interval on it (:func:`path_intervals`), so a
    branch that contradicts an ancestor is not followed. The float32 routing is
    :meth:`TreePolicy.leaf_boxes`' (left: ``x <= floor32(t)``; right: ``x >=``
    the next float32; on integral features, the integers around them).
    ``paths``: :func:`path_intervals` of the tree, when already computed.
    """
    t_left, t_right, L, H = path_intervals(tree) if paths is None else paths
    out = np.zeros(tree.node_count, dtype=bool)
    box = np.flatnonzero((LO <= HI).all(1))
    node = np.zeros(box.size, dtype=np.int64)
    is_leaf = tree.is_leaf
    while node.size:
        out[node] = True
        inner = ~is_leaf[node]
        node, box = node[inner], box[inner]
        f = tree.feature[node]
        lo = np.maximum(LO[box, f], L[node])
        hi = np.minimum(HI[box, f], H[node])
        go_l = lo <= np.minimum(hi, t_left[node])
        go_r = np.maximum(lo, t_right[node]) <= hi
        node = np.concatenate([tree.left[node][go_l], tree.right[node][go_r]])
        box = np.concatenate([box[go_l], box[go_r]])
    return out


def path_intervals(tree):
    """Per node: the split points ``(t_left, t_right)`` of its test and the interval
    ``[L, H]`` its ancestors allow for its tested feature (arrays over node ids).

    Computed once per tree (its node arrays are read-only), read-only arrays.
    """
    if tree not in _PATHS:
        out = _path_intervals(tree)
        for a in out:
            a.flags.writeable = False
        _PATHS[tree] = out
    return _PATHS[tree]


#: :func:`path_intervals` per live tree.
_PATHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _path_intervals(tree):
    integral = np.asarray(tree.schema.integral, dtype=bool)
    t32 = tree._threshold32.astype(np.float64)
    above = _float32.next_up(tree._threshold32).astype(np.float64)
    on_int = integral[tree.feature]
    t_left = np.where(on_int, np.floor(t32), t32)
    t_right = np.where(on_int, np.ceil(above), above)
    L = np.full(tree.node_count, -np.inf)
    H = np.full(tree.node_count, np.inf)
    nodes = np.flatnonzero(~tree.is_leaf)
    f = tree.feature[nodes]
    child, anc = nodes, tree.parents[nodes]
    keep = anc >= 0
    nodes, f, child, anc = nodes[keep], f[keep], child[keep], anc[keep]
    while nodes.size:
        same = tree.feature[anc] == f
        left = tree.left[anc] == child
        up, down = same & left, same & ~left
        H[nodes[up]] = np.minimum(H[nodes[up]], t_left[anc[up]])
        L[nodes[down]] = np.maximum(L[nodes[down]], t_right[anc[down]])
        child, anc = anc, tree.parents[anc]
        keep = anc >= 0
        nodes, f, child, anc = nodes[keep], f[keep], child[keep], anc[keep]
    return t_left, t_right, L, H
