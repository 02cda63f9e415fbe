"""Small repaired trees: patches, patches shared across a subtree, and sibling merges.

The realiser's part tree of a flagged leaf becomes a *patch*: a small tree of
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


def patch_of(node):
    """A :class:`~._realize._Node` tree as a patch: an int label or ``(f, t, left, right)``,
    with equal children collapsed and runs of tests on one feature rebuilt minimal."""
    if node.split is None:
        return int(node.action)
    left, right = patch_of(node.left), patch_of(node.right)
    if left == right:
        return left
    return _one_feature((node.split[0], node.split[1], left, right))


def _one_feature(p):
    """A subtree whose tests all read one feature is a step function of it: rebuilt with
    one test per change of label (the realiser cuts guard by guard, e.g. on each value
    of ``prev_action`` a set-membership guard names, where the label changes less often)."""
    f = p[0]
    cuts: list = []  # (threshold, label of the interval ending there), in order

    def walk(q) -> bool:
        if isinstance(q, int):
            cuts.append(q)
            return True
        if q[0] != f:
            return False
        if not walk(q[2]):
            return False
        cuts.append(q[1])
        return walk(q[3])

    if not walk(p):
        return p
    # cuts alternates label, threshold, label, ...: merge runs of one label.
    labels, thresholds = [cuts[0]], []
    for k in range(1, len(cuts), 2):
        if cuts[k + 1] != labels[-1]:
            thresholds.append(cuts[k])
            labels.append(cuts[k + 1])

    def rebuild(lo: int, hi: int):
        # Labels lo..hi (inclusive) with the thresholds between them: balanced.
        if lo == hi:
            return labels[lo]
        mid = (lo + hi) // 2
        return (f, thresholds[mid], rebuild(lo, mid), rebuild(mid + 1, hi))

    return rebuild(0, len(labels) - 1)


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


def place(tree: TreePolicy, leaves: list[int], patches: list, boxes) -> dict:
    """Where each patch goes: ``{node: (patch, covered flagged leaves)}``.

    ``boxes``: the tree's leaf boxes (``tree.leaf_boxes(domain=True)``), used
    to test compatibility; ``leaves``/``patches``: the flagged leaves and theirs.
    A flagged leaf climbs while its sibling's whole subtree is compatible with its
    patch; only the subtrees a climb reaches are walked.
    """
    left, right = tree.left.tolist(), tree.right.tolist()
    parent = [-1] * tree.node_count
    for i, (a, b) in enumerate(zip(left, right, strict=True)):
        if a >= 0:
            parent[a] = parent[b] = i
    box_row = {int(leaf): k for k, leaf in enumerate(boxes.leaves.tolist())}
    action = tree.action
    patch_of_leaf = dict(zip(leaves, patches, strict=True))
    out: dict = {}
    groups: dict = {}
    for leaf, p in zip(leaves, patches, strict=True):
        groups.setdefault(p, []).append(leaf)
    for p, members in groups.items():
        if len(members) < 2 or keep_count(p) > 1:
            for leaf in members:
                out[leaf] = (p, [leaf])
            continue
        good: dict[int, bool] = {}

        def subtree_ok(node, p=p, good=good) -> bool:
            if node not in good:
                under, stack = [], [node]
                while stack:
                    i = stack.pop()
                    if left[i] < 0:
                        under.append(i)
                    else:
                        stack += [left[i], right[i]]
                ok = True
                plain = []
                for leaf in under:
                    q = patch_of_leaf.get(leaf)
                    if q is None:
                        plain.append(box_row[leaf])
                    elif q != p:
                        ok = False
                        break
                if ok and plain:
                    rows = np.array(plain, dtype=np.int64)
                    fit = _compatible(
                        p, boxes.low[rows], boxes.high[rows], action[boxes.leaves[rows]]
                    )
                    ok = bool((fit | boxes.empty[rows]).all())
                good[node] = ok
            return good[node]

        tops: dict[int, list] = {}
        for leaf in members:
            top = leaf
            while parent[top] >= 0:
                up = parent[top]
                if not subtree_ok(right[up] if left[up] == top else left[up]):
                    break
                top = up
            tops.setdefault(top, []).append(leaf)
        for top, under in tops.items():
            if len(under) >= 2:
                out[top] = (p, under)
            else:
                out[under[0]] = (p, under)
    return out


def build(tree: TreePolicy, placed: dict, *, provenance) -> tuple[TreePolicy, np.ndarray]:
    """The tree with every placed patch, merged and renumbered; and ``origin`` per node."""
    L, R = tree.left.tolist(), tree.right.tolist()
    F, T, A = tree.feature.tolist(), tree.threshold.tolist(), tree.action.tolist()
    left, right, feature, threshold, action, origin = [], [], [], [], [], []

    def new_node(f, t, a, o) -> int:
        left.append(-1)
        right.append(-1)
        feature.append(f)
        threshold.append(t)
        action.append(a)
        origin.append(o)
        return len(left) - 1

    # Items: ("old", node, patched?) or ("patch", patch, node the KEEP leaves lead to).
    root_slot = [None]
    stack = [(("old", 0, False), None, 0)]
    while stack:
        item, at, side = stack.pop()
        if item[0] == "old":
            _, i, patched = item
            if not patched and i in placed:
                p = placed[i][0]
                stack.append((("patch", p, i), at, side))
                continue
            if L[i] < 0:
                k = new_node(-1, 0.0, A[i], i)
            else:
                k = new_node(F[i], T[i], -1, -1)
                stack.append((("old", R[i], False), k, 1))
                stack.append((("old", L[i], False), k, 0))
        else:
            _, p, i = item
            if isinstance(p, tuple):
                f, t, pl, pr = p
                k = new_node(int(f), float(t), -1, -1)
                stack.append((("patch", pr, i), k, 1))
                stack.append((("patch", pl, i), k, 0))
            elif p == KEEP:
                stack.append((("old", i, True), at, side))
                continue
            else:
                k = new_node(-1, 0.0, int(p), -1)
        if at is None:
            root_slot[0] = k
        elif side == 0:
            left[at] = k
        else:
            right[at] = k
    # Sibling leaves with one action merge when one of them is new (children come after
    # their parent in preorder, so one backward pass merges whole chains).
    for i in range(len(left) - 1, -1, -1):
        a, b = left[i], right[i]
        if a < 0 or left[a] >= 0 or left[b] >= 0 or action[a] != action[b]:
            continue
        if origin[a] >= 0 and origin[b] >= 0:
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
    out = TreePolicy(
        schema=tree.schema,
        left=[new_id[left[i]] if left[i] >= 0 else -1 for i in keep],
        right=[new_id[right[i]] if right[i] >= 0 else -1 for i in keep],
        feature=[feature[i] for i in keep],
        threshold=[threshold[i] for i in keep],
        action=[action[i] for i in keep],
        provenance=provenance,
    )
    return out, np.array([origin[i] for i in keep], dtype=np.int64)
