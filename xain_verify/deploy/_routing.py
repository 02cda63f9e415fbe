"""The node arrays every export is generated from, and the comparison that names a changed node.

An export never sees the tree's float64 thresholds: it is generated from
:func:`routing`, the arrays the certificate's content hash covers (children,
features, actions) with each threshold replaced by the float32 value the tree
actually compares against (:attr:`TreePolicy.threshold32`). Reading an
artifact back gives the same arrays, and :func:`differences` compares them
node by node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError

_LEAF = -1


@dataclass(frozen=True)
class Routing:
    """A tree as an export sees it: node arrays in the tree's node order.

    Attributes
    ----------
    left, right, feature, action : ndarray of int64
        As in :class:`~xain_verify.model.TreePolicy` (``-1`` where unused).
    threshold : ndarray of float32
        The float32 threshold of each internal node (``0`` at leaves): a
        state goes left iff ``x[feature] <= threshold`` compared in float32.
    """

    left: np.ndarray
    right: np.ndarray
    feature: np.ndarray
    threshold: np.ndarray
    action: np.ndarray

    @property
    def node_count(self) -> int:
        return int(self.left.size)

    @property
    def is_leaf(self) -> np.ndarray:
        return self.left == _LEAF

    @property
    def depth(self) -> int:
        """Longest root-to-leaf path (children come after their parents)."""
        depth = np.zeros(self.node_count, dtype=np.int64)
        for n in np.flatnonzero(~self.is_leaf):  # increasing ids: parents first
            depth[self.left[n]] = depth[self.right[n]] = depth[n] + 1
        return int(depth.max())

    def predict(self, X) -> np.ndarray:
        """The action of each float32 state, routed through these arrays (the reference)."""
        X = np.asarray(X, dtype=np.float32)
        node = np.zeros(X.shape[0], dtype=np.int64)
        rows = np.arange(X.shape[0])
        active = rows[~self.is_leaf[node]]
        while active.size:
            nd = node[active]
            go_left = X[active, self.feature[nd]] <= self.threshold[nd]
            node[active] = np.where(go_left, self.left[nd], self.right[nd])
            active = active[~self.is_leaf[node[active]]]
        return self.action[node]


def routing(tree) -> Routing:
    """The arrays of ``tree`` that an export encodes."""
    return Routing(
        left=np.array(tree.left),
        right=np.array(tree.right),
        feature=np.array(tree.feature),
        threshold=np.array(tree.threshold32, dtype=np.float32),
        action=np.array(tree.action),
    )


def checked(left, right, feature, threshold, action, *, n_features: int, n_actions: int) -> Routing:
    """Arrays read from an artifact, checked to form a tree (else :class:`InputError`).

    Leaves get the canonical filler, so that a well-formed artifact reads back
    to exactly the arrays it was written from.
    """
    left, right, feature, action = (
        np.asarray(a, dtype=np.int64) for a in (left, right, feature, action)
    )
    threshold = np.asarray(threshold, dtype=np.float32)
    n = left.size
    if n == 0 or any(a.size != n for a in (right, feature, threshold, action)):
        raise InputError("the node arrays have different lengths")
    leaf = left == _LEAF
    internal = ~leaf
    ids = np.arange(n)
    for name, child in (("left", left), ("right", right)):
        bad = np.flatnonzero(internal & ((child <= ids) | (child >= n)))
        if bad.size:
            raise InputError(f"node {bad[0]}: {name} child {child[bad[0]]} is not a later node")
    bad = np.flatnonzero(leaf != (right == _LEAF))
    if bad.size:
        raise InputError(f"node {bad[0]}: one child only")
    parents = np.bincount(np.concatenate([left[internal], right[internal]]), minlength=n)
    bad = np.flatnonzero(parents[1:] != 1)
    if bad.size:
        raise InputError(f"node {bad[0] + 1}: {parents[bad[0] + 1]} parents, not 1")
    bad = np.flatnonzero(internal & ((feature < 0) | (feature >= n_features)))
    if bad.size:
        raise InputError(f"node {bad[0]}: feature {feature[bad[0]]} out of range")
    bad = np.flatnonzero(leaf & ((action < 0) | (action >= n_actions)))
    if bad.size:
        raise InputError(f"node {bad[0]}: action {action[bad[0]]} out of range")
    if np.isnan(threshold).any():
        raise InputError(f"node {np.flatnonzero(np.isnan(threshold))[0]}: threshold is NaN")
    return Routing(
        left=left,
        right=np.where(leaf, _LEAF, right),
        feature=np.where(leaf, _LEAF, feature),
        threshold=np.where(leaf, np.float32(0), threshold).astype(np.float32),
        action=np.where(leaf, action, _LEAF),
    )


def hex32(value) -> str:
    """A float32 value as an exact C99 hex-float literal without suffix (``0x1.99999ap-3``)."""
    v = float(np.float32(value))
    if v in (np.inf, -np.inf):
        return "-INFINITY" if v < 0 else "INFINITY"
    mantissa, _, exponent = v.hex().partition("p")
    if "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    return f"{mantissa}p{exponent}"


def _ulps(a: np.float32, b: np.float32) -> int:
    """Signed distance from ``b`` to ``a`` in float32 steps."""

    def key(x):
        i = int(np.float32(x).view(np.int32))
        return i if i >= 0 else -(i & 0x7FFFFFFF)

    return key(a) - key(b)


def differences(expected: Routing, got: Routing, *, limit: int = 5) -> list[str]:
    """Where ``got`` (read from an artifact) differs from ``expected`` (the tree), node by node.

    Returns at most ``limit`` lines (and one saying how many more), each
    naming the node: ``node 17: threshold 0x1.99999cp-3 in the artifact, the
    tree compares at 0x1.99999ap-3 (1 ulp above)``. Empty when they agree.
    """
    if got.node_count != expected.node_count:
        return [f"the artifact has {got.node_count} nodes, the tree {expected.node_count}"]
    out: list[str] = []
    bad_nodes = set()
    for name in ("left", "right", "feature", "action", "threshold"):
        a, b = getattr(got, name), getattr(expected, name)
        if name == "threshold":
            diff = (a.view(np.int32) != b.view(np.int32)) & ~expected.is_leaf
        else:
            diff = a != b
        for n in np.flatnonzero(diff):
            bad_nodes.add(int(n))
            if len(out) >= limit:
                continue
            if name == "threshold":
                steps = _ulps(a[n], b[n])
                side = "above" if steps > 0 else "below"
                out.append(
                    f"node {n}: threshold {hex32(a[n])} in the artifact, the tree compares at "
                    f"{hex32(b[n])} ({abs(steps)} ulp {side})"
                )
            else:
                out.append(f"node {n}: {name} {a[n]} in the artifact, {b[n]} in the tree")
    total = len(bad_nodes)
    if total and len(out) < total:
        out.append(f"{total} nodes differ in all")
    return out
