"""Small repaired trees: patches, patches shared across a subtree, and sibling merges.

The realiser's part tree of a flagged leaf becomes a *patch* (:func:`._realize.join`): a small tree of
tests whose leaves are actions or :data:`~._realize.KEEP` ("the leaf's own
action"). Equal subtrees under one test collapse (the test decides nothing).

A patch is placed, in this order of preference:

* **shared above a subtree**: when every leaf under a node either has the same
  patch or is *compatible* with it (no state of the leaf's box reaches a
  patch leaf whose action differs from the leaf's own), the patch is put once
  above that node, its ``KEEP`` leaf leading to the node's unchanged subtree
  (patches with exactly one ``KEEP`` leaf; a patch with none replaces the
  whole subtree). The function is the one the per-leaf patches give, state by
  state, so behaviour is unchanged; only the tests are shared. The highest
  such node is used when it holds at least two flagged leaves.
* **at the leaf**: the patch replaces the leaf, its ``KEEP`` leaves keeping the
  leaf's action.

Then two sibling leaves with one action, one of them new, merge into one leaf.
The output is renumbered in depth-first preorder (left first, as scikit-learn
numbers trees); ``origin`` maps each new node to the input leaf it descends
from unchanged (same action, a sub-box of that leaf), or -1 for a node the
repair made.
"""

from __future__ import annotations

import numpy as np

from ..model import TreePolicy
from ._realize import KEEP


def patch_size(p) -> int:
    return 1 if isinstance(p, int) else 1 + patch_size(p[2]) + patch_size(p[3])


def keep_count(p) -> int:
    if isinstance(p, int):
        return int(p == KEEP)
    return keep_count(p[2]) + keep_count(p[3])


def _firing_paths(p, path=()):
    """``(constraints, action)`` per non-KEEP leaf; a constraint is ``(f, t, went_right)``."""
    if isinstance(p, int):
        return [] if p == KEEP else [(path, p)]
    f, t, left, right = p
    return _firing_paths(left, (*path, (f, t, False))) + _firing_paths(right, (*path, (f, t, True)))


def _compatible(p, lo, hi, action) -> np.ndarray:
    """Per leaf box (rows of ``lo``/``hi``, own action ``action``): no state of the box
    reaches a leaf of patch ``p`` with another action."""
    ok = np.ones(lo.shape[0], dtype=bool)
    for path, a in _firing_paths(p):
        meets = action != a
        for f, t, went_right in path:
            # x <= t is possible iff lo <= t; x > t iff hi > t (float32 values, integers).
            meets = meets & ((hi[:, f] > t) if went_right else (lo[:, f] <= t))
        ok &= ~meets
    return ok


def _same_on_box(p, q, lo, hi, own, integral) -> bool:
    """Whether patches ``p`` and ``q`` give every state of the box ``lo..hi`` (float32
    bounds, inclusive) the same action, ``KEEP`` read as ``own``."""
    stack = [(p, q, lo, hi)]
    while stack:
        a, b, lo, hi = stack.pop()
        if isinstance(a, tuple) or isinstance(b, tuple):
            first = a if isinstance(a, tuple) else b
            f, t = first[0], first[1]
            if lo[f] <= t:  # some state goes left (x <= t)
                h = hi.copy()
                h[f] = np.floor(t) if integral[f] else t
                stack.append((a[2] if a is first else a, b[2] if b is first else b, lo, h))
            if hi[f] > t:  # some state goes right
                lw = lo.copy()
                lw[f] = (
                    np.floor(t) + 1
                    if integral[f]
                    else float(np.nextafter(np.float32(t), np.float32(np.inf)))
                )
                stack.append((a[3] if a is first else a, b[3] if b is first else b, lw, hi))
        elif (own if a == KEEP else a) != (own if b == KEEP else b):
            return False
    return True


def place(tree: TreePolicy, leaves: list[int], patches: list, boxes) -> dict:
    """Where each patch goes: ``{node: (patch, covered flagged leaves)}``.

    ``boxes``: the tree's leaf boxes (``tree.leaf_boxes(domain=True)``), used
    to test compatibility; ``leaves``/``patches``: the flagged leaves and theirs.
    A flagged leaf climbs while its sibling's whole subtree agrees with its patch
    (with at most one ``KEEP`` leaf): every leaf there is unflagged and compatible
    with it, or flagged, not yet covered, and given the same action state by state
    by this patch as by its own on its box (a leaf whose box decides some of the
    patch's tests has a shorter patch of the same function). Patches are taken in
    the order of their first leaf; a leaf covered once is not covered again.
    Only the subtrees a climb reaches are walked.
    """
    left, right = tree.left.tolist(), tree.right.tolist()
    parent = [-1] * tree.node_count
    for i, (a, b) in enumerate(zip(left, right, strict=True)):
        if a >= 0:
            parent[a] = parent[b] = i
    # The leaves under a node are one run of the leaves in preorder: span[node].
    order_leaves, span, stack = [], {}, [(0, False)]
    while stack:
        i, done = stack.pop()
        if done:
            span[i] = (span[i][0], len(order_leaves))
        elif left[i] < 0:
            span[i] = (len(order_leaves), len(order_leaves) + 1)
            order_leaves.append(i)
        else:
            span[i] = (len(order_leaves), -1)
            stack += [(i, True), (right[i], False), (left[i], False)]
    box_row = {int(leaf): k for k, leaf in enumerate(boxes.leaves.tolist())}
    rows_in_order = np.array([box_row[leaf] for leaf in order_leaves], dtype=np.int64)
    is_flagged = np.zeros(len(order_leaves), dtype=bool)
    position = {leaf: k for k, leaf in enumerate(order_leaves)}
    for leaf in leaves:
        is_flagged[position[leaf]] = True
    action = tree.action
    integral = np.asarray(tree.schema.integral, dtype=bool)
    patch_of_leaf = dict(zip(leaves, patches, strict=True))
    covered: set = set()
    out: dict = {}
    groups: dict = {}
    for leaf, p in zip(leaves, patches, strict=True):
        groups.setdefault(p, []).append(leaf)
    for p, members in groups.items():
        if keep_count(p) > 1:
            continue
        good: dict[int, bool] = {}

        def subtree_ok(node, p=p, good=good) -> bool:
            if node not in good:
                a, b = span[node]
                ok = True
                for k in np.flatnonzero(is_flagged[a:b]).tolist():
                    leaf = order_leaves[a + k]
                    q = patch_of_leaf[leaf]
                    if leaf in covered:
                        ok = False
                    elif q != p:
                        r = box_row[leaf]
                        ok = not boxes.empty[r] and _same_on_box(
                            p,
                            q,
                            boxes.low[r].astype(np.float64),
                            boxes.high[r].astype(np.float64),
                            int(action[leaf]),
                            integral,
                        )
                    if not ok:
                        break
                plain = rows_in_order[a:b][~is_flagged[a:b]]
                if ok and plain.size:
                    fit = _compatible(
                        p, boxes.low[plain], boxes.high[plain], action[boxes.leaves[plain]]
                    )
                    ok = bool((fit | boxes.empty[plain]).all())
                good[node] = ok
            return good[node]

        tops: dict[int, None] = {}
        for leaf in members:
            if leaf in covered:
                continue
            top = leaf
            while parent[top] >= 0:
                up = parent[top]
                if not subtree_ok(right[up] if left[up] == top else left[up]):
                    break
                top = up
            tops[top] = None
        for top in tops:
            a, b = span[top]
            under = [order_leaves[a + k] for k in np.flatnonzero(is_flagged[a:b]).tolist()]
            if len(under) >= 2:
                out[top] = (p, sorted(under))
                covered.update(under)
    for leaf, p in zip(leaves, patches, strict=True):
        if leaf not in covered:
            out[leaf] = (p, [leaf])
    return out


def build(tree: TreePolicy, placed: dict, *, provenance) -> tuple[TreePolicy, np.ndarray]:
    """The tree with every placed patch, simplified and renumbered; and ``origin`` per node.

    Two simplifications keep the function (every state's action) unchanged:

    * a test decided by the tests above it (the path already bounds its feature on
      one side of the threshold: a patch placed above a subtree that tests the same
      cell) is dropped, its reachable child taking its place;
    * a test whose two children are leaves with one action becomes that leaf,
      bottom-up, so a whole subtree of one action is one leaf (the input's own
      redundant splits included).
    """
    L, R = tree.left.tolist(), tree.right.tolist()
    F, T, A = tree.feature.tolist(), tree.threshold.tolist(), tree.action.tolist()
    left, right, feature, threshold, action, origin = [], [], [], [], [], []
    # Items: ("old", node, patched?) or ("patch", patch, node the KEEP leaves lead to),
    # with the path's bounds {feature: (low, high)} (the state has low < x <= high).
    root_slot = [None]
    stack = [(("old", 0, False), None, 0, {})]
    inf = float("inf")
    while stack:
        item, at, side, bounds = stack.pop()
        if item[0] == "old":
            _, i, patched = item
            if not patched and i in placed:
                stack.append((("patch", placed[i][0], i), at, side, bounds))
                continue
            if L[i] < 0:
                k = len(left)
                left.append(-1), right.append(-1), feature.append(-1), threshold.append(0.0)
                action.append(A[i]), origin.append(i)
            else:
                f, t = F[i], T[i]
                low, high = bounds.get(f, (-inf, inf))
                if high <= t or low >= t:  # decided by the path
                    stack.append((("old", L[i] if high <= t else R[i], False), at, side, bounds))
                    continue
                k = len(left)
                left.append(-1), right.append(-1), feature.append(f), threshold.append(t)
                action.append(-1), origin.append(-1)
                stack.append((("old", R[i], False), k, 1, {**bounds, f: (t, high)}))
                stack.append((("old", L[i], False), k, 0, {**bounds, f: (low, t)}))
        else:
            _, p, i = item
            if isinstance(p, tuple):
                f, t, pl, pr = p
                f, t = int(f), float(t)
                low, high = bounds.get(f, (-inf, inf))
                if high <= t or low >= t:
                    stack.append((("patch", pl if high <= t else pr, i), at, side, bounds))
                    continue
                k = len(left)
                left.append(-1), right.append(-1), feature.append(f), threshold.append(t)
                action.append(-1), origin.append(-1)
                stack.append((("patch", pr, i), k, 1, {**bounds, f: (t, high)}))
                stack.append((("patch", pl, i), k, 0, {**bounds, f: (low, t)}))
            elif p == KEEP:
                stack.append((("old", i, True), at, side, bounds))
                continue
            else:
                k = len(left)
                left.append(-1), right.append(-1), feature.append(-1), threshold.append(0.0)
                action.append(int(p)), origin.append(-1)
        if at is None:
            root_slot[0] = k
        elif side == 0:
            left[at] = k
        else:
            right[at] = k
    # Sibling leaves with one action merge (children come after their parent in
    # preorder, so one backward pass merges whole subtrees of one action).
    for i in range(len(left) - 1, -1, -1):
        a, b = left[i], right[i]
        if a < 0 or left[a] >= 0 or left[b] >= 0 or action[a] != action[b]:
            continue
        left[i] = right[i] = feature[i] = -1
        threshold[i], action[i], origin[i] = 0.0, action[a], -1
    # Renumber the reachable nodes in preorder.
    keep, stack = [], [root_slot[0]]
    while stack:
        i = stack.pop()
        keep.append(i)
        if left[i] >= 0:
            stack += [right[i], left[i]]
    new_id = {old: k for k, old in enumerate(keep)}
    new_id[-1] = -1
    out = TreePolicy(
        schema=tree.schema,
        left=[new_id[left[i]] for i in keep],
        right=[new_id[right[i]] for i in keep],
        feature=[feature[i] for i in keep],
        threshold=[threshold[i] for i in keep],
        action=[action[i] for i in keep],
        provenance=provenance,
    )
    return out, np.array([origin[i] for i in keep], dtype=np.int64)
