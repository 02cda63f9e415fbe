"""Tree editing: new trees from old ones, with every change recorded.

Edits never mutate a tree: they return a new :class:`TreePolicy` whose
provenance records the parent's content hash and provenance and one entry
per change. Node ids are stable: a replaced leaf keeps its id (it becomes
the root of the new subtree) and new nodes are appended after the last
node, so parent-before-child order holds and a change's ``leaf`` names the
same node in the parent and in the child.

A subtree is an action index (a leaf) or a :class:`Split`. A split's
threshold must be a float32 value: with scikit-learn's routing a float32
state goes left iff ``x <= threshold``, so the split routes exactly the
states it says it routes (no rounding between the threshold written and the
one applied).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Change", "Split", "edit", "node_origins", "subtree_nodes", "subtree_to_json"]


@dataclass(frozen=True)
class Split:
    """An internal node of a new subtree: ``x[feature] <= threshold`` goes ``left``.

    Parameters
    ----------
    feature : int
    threshold : float
        A float32 value (``float(np.float32(t)) == t``), finite.
    left, right : int or Split
        Action index (leaf) or a further split.
    """

    feature: int
    threshold: float
    left: int | Split
    right: int | Split


@dataclass(frozen=True)
class Change:
    """Replace leaf ``leaf`` by ``new`` (an action index or a :class:`Split`).

    ``info`` is plain JSON recorded with the change (e.g. the spec and rule
    that asked for it).
    """

    leaf: int
    new: int | Split
    info: dict = field(default_factory=dict)


def subtree_nodes(sub: int | Split) -> int:
    """Number of nodes of a subtree (1 for a leaf)."""
    if isinstance(sub, Split):
        return 1 + subtree_nodes(sub.left) + subtree_nodes(sub.right)
    return 1


def subtree_to_json(sub: int | Split, schema):
    """A subtree as JSON: an action name, or ``{feature, threshold, left, right}``."""
    return _subtree_json(sub, schema.feature_names, schema.action_names)


def _subtree_json(sub, features, actions):
    def walk(n):
        if isinstance(n, Split):
            return {
                "feature": features[n.feature],
                "threshold": n.threshold,
                "left": walk(n.left),
                "right": walk(n.right),
            }
        return actions[int(n)]

    return walk(sub)


def _check_subtree(sub, schema, where: str) -> None:
    n_features, n_actions = schema.n_features, schema.n_actions

    def walk(n):
        if isinstance(n, Split):
            if not 0 <= int(n.feature) < n_features:
                raise ValueError(f"{where}: feature {n.feature} is out of range")
            t = float(n.threshold)
            if not math.isfinite(t) or float(np.float32(t)) != t:
                raise ValueError(f"{where}: threshold {t!r} is not a finite float32 value")
            walk(n.left)
            walk(n.right)
        elif not (isinstance(n, (int, np.integer)) and 0 <= int(n) < n_actions):
            raise ValueError(f"{where}: {n!r} is not an action index of schema {schema.name!r}")

    walk(sub)


def edit(
    tree,
    changes,
    *,
    method: str = "edit",
    record: dict | None = None,
    parent_hash: str | None = None,
):
    """A new tree with each change applied; see the module docstring.

    Parameters
    ----------
    tree : TreePolicy
    changes : iterable of Change
        At most one change per leaf; every ``leaf`` must be a leaf of ``tree``.
    method : str, default="edit"
        ``provenance.method`` of the new tree.
    record : dict, optional
        Further plain-JSON provenance fields (e.g. a summary).
    parent_hash : str, optional
        ``tree.content_hash``, when the caller already has it (hashing
        re-serialises the whole tree).

    Returns
    -------
    TreePolicy
        Validated like any tree; ``provenance`` holds ``parent`` (content hash
        and provenance of ``tree``) and ``changes`` (leaf, old action, new
        action name or subtree JSON, and each change's ``info``).

    Raises
    ------
    ValueError
        A change on a node that is not a leaf, two changes on one leaf, or a
        subtree that does not fit the schema.
    """
    schema = tree.schema
    features, actions = schema.feature_names, schema.action_names
    changes = list(changes)
    seen: set[int] = set()
    is_leaf = tree.is_leaf
    for c in changes:
        leaf = int(c.leaf)
        if not 0 <= leaf < tree.node_count or not is_leaf[leaf]:
            raise ValueError(f"node {leaf} is not a leaf of the tree")
        if leaf in seen:
            raise ValueError(f"two changes for leaf {leaf}")
        seen.add(leaf)
        _check_subtree(c.new, schema, f"change of leaf {leaf}")
    left, right = tree.left.tolist(), tree.right.tolist()
    feature, threshold = tree.feature.tolist(), tree.threshold.tolist()
    action = tree.action.tolist()

    def place(i: int, sub):
        # Node i exists; make it `sub`, appending its descendants (ids after i).
        # Returns `sub` as JSON (one walk for the nodes and the change log).
        if isinstance(sub, Split):
            kids = []
            for _ in (0, 1):
                kids.append(len(left))
                left.append(-1)
                right.append(-1)
                feature.append(-1)
                threshold.append(0.0)
                action.append(-1)
            left[i], right[i] = kids
            feature[i], threshold[i], action[i] = int(sub.feature), float(sub.threshold), -1
            return {
                "feature": features[sub.feature],
                "threshold": sub.threshold,
                "left": place(kids[0], sub.left),
                "right": place(kids[1], sub.right),
            }
        left[i] = right[i] = feature[i] = -1
        threshold[i] = 0.0
        action[i] = int(sub)
        return actions[int(sub)]

    log = []
    for c in changes:
        leaf = int(c.leaf)
        old = actions[action[leaf]]  # not yet placed: changes are on distinct leaves
        log.append({"leaf": leaf, "old_action": old, "new": place(leaf, c.new), **c.info})
    provenance = {
        "method": method,
        "parent": {
            "content_hash": tree.content_hash if parent_hash is None else parent_hash,
            "provenance": tree.provenance,
        },
        **(record or {}),
        "changes": log,
    }
    return tree.replace(
        left=left,
        right=right,
        feature=feature,
        threshold=threshold,
        action=action,
        provenance=provenance,
    )


def node_origins(edited, n_parent: int) -> np.ndarray:
    """Per node of ``edited`` (a tree :func:`edit` made from a tree of ``n_parent``
    nodes): its node in the parent tree. A kept node is itself; a new node is the
    replaced leaf at the root of its subtree, so its box lies inside that leaf's box.
    """
    anc = np.arange(edited.node_count, dtype=np.int64)
    new = anc >= n_parent
    anc[new] = edited.parents[new]
    # Pointer jumping: parent ids are smaller than child ids, and kept nodes map to
    # themselves, so this ends after about log2(depth of the new subtrees) steps.
    while (m := anc >= n_parent).any():
        anc[m] = anc[anc[m]]
    return anc
