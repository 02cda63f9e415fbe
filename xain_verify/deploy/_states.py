"""The test set an export is run on: every leaf, both sides of every threshold, random states.

* one float32 state inside every leaf's box (in the schema's domain where the
  box meets it; integral features at an integer where the box holds one);
* for every internal node, two states that reach it (a state of its leftmost
  leaf) with the tested feature set to the float32 threshold and to the next
  float32 above it: the two values a rounding error would decide differently;
* random states drawn uniformly from the schema's domain (seeded).
"""

from __future__ import annotations

import numpy as np

from .. import _float32

#: Leaves whose boxes are built at once (memory: 2 x 8 bytes x features per leaf).
_CHUNK = 4096


def _interiors(tree, leaves: np.ndarray) -> np.ndarray:
    dlo, dhi = (b.astype(np.float64) for b in tree.schema.observation_bounds())
    integral = np.asarray(tree.schema.integral, dtype=bool)
    out = np.empty((leaves.size, tree.schema.n_features), dtype=np.float32)
    for s in range(0, leaves.size, _CHUNK):
        boxes = tree.leaf_boxes(leaves=leaves[s : s + _CHUNK])
        low, high = boxes.low, boxes.high
        a, b = np.maximum(low, dlo), np.minimum(high, dhi)
        inside = a <= b
        # A side of the box outside the domain: its finite end nearest the domain.
        a = np.where(inside, a, np.where(low > dhi, low, high))
        b = np.where(inside, b, a)
        with np.errstate(invalid="ignore"):  # a == b == -inf: a box at a -inf threshold
            mid = np.where(a == b, a, a + (b - a) / 2)
        x = _float32.floor_array(mid).astype(np.float64)
        ia, ib = np.ceil(a), np.floor(b)
        whole = integral & (ia <= ib)
        x = np.where(whole, np.floor((ia + ib) / 2), x)
        out[s : s + _CHUNK] = x
    return out


def equivalence_states(tree, *, n_random: int = 100_000, seed: int = 0) -> dict[str, np.ndarray]:
    """The float32 states ``verify-export`` runs an artifact on, by kind.

    Parameters
    ----------
    tree : TreePolicy
    n_random : int, default=100_000
        Random domain states.
    seed : int, default=0

    Returns
    -------
    dict
        ``{"leaf interiors": (n_leaves, n_features), "threshold neighbours":
        (2 * n_internal, n_features), "random": (n_random, n_features)}``,
        float32. Leaves no float32 state reaches (contradictory tests on a
        path) have no interior state.
    """
    leaves = tree.leaves
    inner = _interiors(tree, leaves)
    row = np.full(tree.node_count, -1, dtype=np.int64)
    row[leaves] = np.arange(leaves.size)
    # The leftmost leaf below each node (children come after parents: go backwards).
    rep = row.copy()
    for n in np.flatnonzero(~tree.is_leaf)[::-1]:
        rep[n] = rep[tree.left[n]]
    internal = np.flatnonzero(~tree.is_leaf)
    t32 = tree.threshold32[internal]
    base = inner[rep[internal]]
    cols = tree.feature[internal]
    at, above = base.copy(), base.copy()
    rows = np.arange(internal.size)
    at[rows, cols] = t32
    above[rows, cols] = _float32.next_up(t32)
    reached = tree.apply(inner) == leaves
    return {
        "leaf interiors": inner[reached],
        "threshold neighbours": np.concatenate([at, above]),
        "random": tree.schema.sample(n_random, random_state=seed),
    }
