"""The tree policy: a validated CART tree over a schema, with scikit-learn's routing.

Routing is exactly scikit-learn's: a state is cast to float32, and at an
internal node it goes left when ``float64(x[feature]) <= threshold`` (the
threshold is a float64). Because the input is float32, the set of values that
go left is ``x <= float32_floor(threshold)``; :meth:`TreePolicy.leaf_boxes`
returns, for every leaf, the closed box of float32 states that reach it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .._io import atomic_write_text, canonical_json, sha256_hex
from ..exceptions import InputError
from ._schema import Schema, load_schema

__all__ = ["FORMAT", "FORMAT_VERSION", "MAX_FILE_BYTES", "MAX_NODES", "LeafBoxes", "TreePolicy"]

FORMAT = "xain-tree"
FORMAT_VERSION = 1
#: Trees larger than this are rejected before any work is done on them.
MAX_NODES = 500_000
#: Files larger than this are rejected before they are read.
MAX_FILE_BYTES = 128 * 2**20

_LEAF = -1


def float32_floor(t: np.ndarray) -> np.ndarray:
    """Largest float32 value ``<= t`` for each float64 ``t`` (inf stays inf)."""
    t = np.asarray(t, dtype=np.float64)
    f = t.astype(np.float32)  # round to nearest
    up = f.astype(np.float64) > t
    f[up] = np.nextafter(f[up], np.float32(-np.inf))
    return f


@dataclass(frozen=True)
class LeafBoxes:
    """The exact box of float32 states reaching each leaf.

    Attributes
    ----------
    leaves : ndarray of shape (n_leaves,)
        Node ids of the leaves, in node order.
    low, high : ndarray of shape (n_leaves, n_features), float64
        Closed bounds, float32-representable: a float32 state ``x`` reaches
        ``leaves[k]`` iff ``low[k] <= x <= high[k]`` element-wise. Unbounded
        sides are ``-inf`` / ``+inf``; the schema's domain is not applied.
    """

    leaves: np.ndarray
    low: np.ndarray
    high: np.ndarray


class TreePolicy:
    """A decision-tree policy over a :class:`~xain_verify.model.Schema`.

    Nodes are stored as parallel arrays, in parent-before-child order (node 0
    is the root; every child's id is larger than its parent's, as in
    scikit-learn). Leaves have ``left == right == -1``.

    Parameters
    ----------
    schema : Schema or str
        The schema, or its shipped name or path.
    left, right : array-like of int
        Child ids, ``-1`` at leaves.
    feature : array-like of int
        Feature index tested at each internal node (ignored at leaves).
    threshold : array-like of float
        float64 threshold at each internal node (ignored at leaves).
    action : array-like of int
        Action index at each leaf (ignored at internal nodes).
    provenance : dict, optional
        How the tree was made: ``method``, ``expert``, ``tool_version``,
        ``parameters`` and anything else that is plain JSON.

    Raises
    ------
    InputError
        If the arrays do not form a valid tree over the schema.
    """

    def __init__(
        self,
        *,
        schema: Schema | str,
        left,
        right,
        feature,
        threshold,
        action,
        provenance: dict | None = None,
    ) -> None:
        self.schema = load_schema(schema)
        self.left = np.array(left, dtype=np.int64)
        self.right = np.array(right, dtype=np.int64)
        self.feature = np.array(feature, dtype=np.int64)
        self.threshold = np.array(threshold, dtype=np.float64)
        self.action = np.array(action, dtype=np.int64)
        self.provenance = dict(provenance or {})
        self._validate()
        leaf = self.is_leaf
        # Canonical filler at unused slots, so equal trees hash equally.
        self.feature = np.where(leaf, _LEAF, self.feature)
        self.threshold = np.where(leaf, 0.0, self.threshold)
        self.action = np.where(leaf, self.action, _LEAF)
        self._threshold32 = float32_floor(self.threshold)
        # Immutable: derived facts (parents, depths) are cached.
        for arr in (self.left, self.right, self.feature, self.threshold, self.action):
            arr.flags.writeable = False

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        left, right, feature, threshold, action = (
            self.left,
            self.right,
            self.feature,
            self.threshold,
            self.action,
        )
        n = left.shape[0]

        def fail(where: str, problem: str, fix: str | None = None):
            raise InputError(problem, where=where, fix=fix)

        for name, arr in (
            ("right", right),
            ("feature", feature),
            ("threshold", threshold),
            ("action", action),
        ):
            if arr.ndim != 1 or arr.shape[0] != n:
                fail(f"nodes.{name}", f"expected {n} entries like nodes.left, got {arr.size}")
        if n == 0:
            fail("nodes", "a tree needs at least one node")
        if n > MAX_NODES:
            fail("nodes", f"{n} nodes is more than the limit of {MAX_NODES}")
        leaf = left == _LEAF
        bad = np.flatnonzero(leaf != (right == _LEAF))
        if bad.size:
            fail(
                f"nodes[{bad[0]}]", "an internal node needs both children (or neither, for a leaf)"
            )
        internal = ~leaf
        ids = np.arange(n)
        for name, child in (("left", left), ("right", right)):
            bad = np.flatnonzero(internal & ((child < 0) | (child >= n)))
            if bad.size:
                fail(f"nodes.{name}[{bad[0]}]", f"child {child[bad[0]]} is out of range 0..{n - 1}")
            bad = np.flatnonzero(internal & (child <= ids))
            if bad.size:
                fail(
                    f"nodes.{name}[{bad[0]}]",
                    f"child {child[bad[0]]} does not come after its parent (a cycle or back edge)",
                    "nodes must be listed parent before child, as scikit-learn does",
                )
        children = np.concatenate([left[internal], right[internal]])
        parents = np.bincount(children, minlength=n)
        shared = np.flatnonzero(parents > 1)
        if shared.size:
            fail(f"nodes[{shared[0]}]", "node has more than one parent (shared child)")
        orphan = np.flatnonzero(parents[1:] == 0)
        if orphan.size:
            fail(f"nodes[{orphan[0] + 1}]", "node is not reachable from the root")
        nf = self.schema.n_features
        bad = np.flatnonzero(internal & ((feature < 0) | (feature >= nf)))
        if bad.size:
            fail(
                f"nodes.feature[{bad[0]}]", f"feature {feature[bad[0]]} is out of range 0..{nf - 1}"
            )
        bad = np.flatnonzero(internal & ~np.isfinite(threshold))
        if bad.size:
            fail(f"nodes.threshold[{bad[0]}]", f"threshold {threshold[bad[0]]} is not finite")
        na = self.schema.n_actions
        bad = np.flatnonzero(leaf & ((action < 0) | (action >= na)))
        if bad.size:
            fail(
                f"nodes.action[{bad[0]}]",
                f"action {action[bad[0]]} is not in schema {self.schema.name!r} (0..{na - 1})",
            )

    # ------------------------------------------------------------------ structure
    @property
    def node_count(self) -> int:
        return int(self.left.shape[0])

    @property
    def is_leaf(self) -> np.ndarray:
        return self.left == _LEAF

    @property
    def n_leaves(self) -> int:
        return int(self.is_leaf.sum())

    @property
    def leaves(self) -> np.ndarray:
        return np.flatnonzero(self.is_leaf)

    @cached_property
    def depths(self) -> np.ndarray:
        """Depth of every node (root 0)."""
        # Pointer jumping: O(n log depth) in numpy, fast on degenerate chains too.
        parent = self.parents
        depth = (parent >= 0).astype(np.int64)  # distance to `anc`
        anc = parent.copy()
        while (m := anc >= 0).any():
            depth[m] += depth[anc[m]]
            anc[m] = anc[anc[m]]
        depth.flags.writeable = False
        return depth

    @cached_property
    def parents(self) -> np.ndarray:
        """Parent id of every node (``-1`` for the root)."""
        parent = np.full(self.node_count, -1, dtype=np.int64)
        internal = np.flatnonzero(~self.is_leaf)
        parent[self.left[internal]] = internal
        parent[self.right[internal]] = internal
        parent.flags.writeable = False
        return parent

    @property
    def max_depth(self) -> int:
        return int(self.depths.max())

    def action_histogram(self) -> dict[str, int]:
        """Number of leaves per action name (actions that label no leaf included)."""
        counts = np.bincount(self.action[self.is_leaf], minlength=self.schema.n_actions)
        return {a.name: int(c) for a, c in zip(self.schema.actions, counts, strict=True)}

    def path(self, node: int) -> list[tuple[int, bool]]:
        """Internal nodes from the root down to ``node``, each with ``True`` if the path goes left."""
        parent = self.parents
        steps = []
        while node != 0:
            p = int(parent[node])
            steps.append((p, bool(self.left[p] == node)))
            node = p
        return steps[::-1]

    def describe_path(self, node: int) -> list[str]:
        """The conditions on the path to ``node`` in feature names, e.g. ``goal_dist <= 1.5``."""
        names = self.schema.feature_names
        out = []
        for p, went_left in self.path(node):
            op = "<=" if went_left else ">"
            out.append(f"{names[self.feature[p]]} {op} {float(self.threshold[p])!r}")
        return out

    # ------------------------------------------------------------------ semantics
    def _as_states(self, X) -> np.ndarray:
        X = np.asarray(X)
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self.schema.n_features:
            raise InputError(
                f"states must have shape (n, {self.schema.n_features}), got {X.shape}",
            )
        X = X.astype(np.float32)
        if np.isnan(X).any():
            raise InputError("states contain NaN, which is outside every schema domain")
        return X

    def apply(self, X) -> np.ndarray:
        """Leaf id reached by each state, with scikit-learn's float32 routing."""
        X = self._as_states(X)
        node = np.zeros(X.shape[0], dtype=np.int64)
        active = np.flatnonzero(~self.is_leaf[node])
        rows = np.arange(X.shape[0])
        while active.size:
            nd = node[active]
            go_left = X[rows[active], self.feature[nd]] <= self._threshold32[nd]
            node[active] = np.where(go_left, self.left[nd], self.right[nd])
            active = active[~self.is_leaf[node[active]]]
        return node

    def predict(self, X) -> np.ndarray:
        """Action index chosen for each state."""
        return self.action[self.apply(X)]

    def leaf_boxes(self) -> LeafBoxes:
        """The exact float32 box of every leaf; see :class:`LeafBoxes`."""
        n, nf = self.node_count, self.schema.n_features
        leaf = self.is_leaf
        out_leaves, out_low, out_high = [], [], []
        # Breadth-first, one level at a time: memory is one level's boxes plus the output.
        level = np.array([0])
        low = np.full((1, nf), -np.inf)
        high = np.full((1, nf), np.inf)
        while level.size:
            is_leaf = leaf[level]
            out_leaves.append(level[is_leaf])
            out_low.append(low[is_leaf])
            out_high.append(high[is_leaf])
            inner = level[~is_leaf]
            lo, hi = low[~is_leaf], high[~is_leaf]
            f = self.feature[inner]
            t32 = self._threshold32[inner].astype(np.float64)
            k = np.arange(inner.size)
            lo_l, hi_l = lo, hi.copy()
            hi_l[k, f] = np.minimum(hi_l[k, f], t32)
            lo_r, hi_r = lo.copy(), hi
            above = np.nextafter(self._threshold32[inner], np.float32(np.inf)).astype(np.float64)
            lo_r[k, f] = np.maximum(lo_r[k, f], above)
            level = np.concatenate([self.left[inner], self.right[inner]])
            low = np.concatenate([lo_l, lo_r])
            high = np.concatenate([hi_l, hi_r])
        leaves = np.concatenate(out_leaves)
        order = np.argsort(leaves)
        assert leaves.shape[0] == int(leaf.sum()) and n > 0
        return LeafBoxes(
            leaves=leaves[order],
            low=np.concatenate(out_low)[order],
            high=np.concatenate(out_high)[order],
        )

    # ------------------------------------------------------------------ editing
    def with_leaf_actions(self, actions, *, method: str = "edit", record=None) -> TreePolicy:
        """A new tree with leaf actions replaced (``{leaf: action index or name}``).

        Nothing is mutated; the new tree's provenance records this tree's
        content hash and every change (:func:`xain_verify.model.edit`).
        """
        from ._edit import Change, edit

        changes = [Change(int(leaf), self._action_index(a)) for leaf, a in actions.items()]
        return edit(self, changes, method=method, record=record)

    def split_leaf(
        self, leaf: int, feature, threshold: float, *, left, right, method: str = "edit"
    ) -> TreePolicy:
        """A new tree where ``leaf`` tests ``x[feature] <= threshold`` (a float32 value).

        ``left`` and ``right`` are the new leaves' actions (index or name);
        ``feature`` is an index or a feature name. Node ids are kept; the two
        new leaves are appended.
        """
        from ._edit import Change, Split, edit

        f = (
            feature
            if isinstance(feature, (int, np.integer))
            else self.schema.feature_index(feature)
        )
        sub = Split(int(f), float(threshold), self._action_index(left), self._action_index(right))
        return edit(self, [Change(int(leaf), sub)], method=method)

    def _action_index(self, a) -> int:
        return int(a) if isinstance(a, (int, np.integer)) else self.schema.action_index(a)

    # ------------------------------------------------------------------ artifact
    def to_dict(self) -> dict:
        """The JSON document of the tree artifact (format described in README.md)."""
        doc = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "schema": {"name": self.schema.name, "hash": self.schema.hash},
            "feature_names": self.schema.feature_names,
            "action_names": self.schema.action_names,
            "nodes": {
                "left": self.left.tolist(),
                "right": self.right.tolist(),
                "feature": self.feature.tolist(),
                "threshold": self.threshold.tolist(),
                "action": self.action.tolist(),
            },
            "provenance": self.provenance,
        }
        doc["content_hash"] = sha256_hex(canonical_json(doc))
        return doc

    @property
    def content_hash(self) -> str:
        """``sha256:`` hash of the artifact's content (everything but the hash field)."""
        return self.to_dict()["content_hash"]

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the tree artifact atomically (a temporary file, then a rename)."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], *, schema: Schema | str | None = None
    ) -> TreePolicy:
        """Read and validate a tree artifact.

        Parameters
        ----------
        path : path-like
            The ``.json`` tree file.
        schema : Schema or str, optional
            Schema to use instead of the shipped one the file names (the hash
            must still match).

        Raises
        ------
        InputError
            With the file and the place of the first problem found.
        """
        path = Path(path)
        try:
            return _load(cls, path, schema)
        except InputError as exc:
            raise exc.located(path=path) from None

    def __repr__(self) -> str:
        return (
            f"TreePolicy(schema={self.schema.name!r}, nodes={self.node_count}, "
            f"leaves={self.n_leaves})"
        )


def _load(cls, path: Path, schema) -> TreePolicy:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise InputError(f"cannot read tree file ({exc.strerror})") from None
    if size > MAX_FILE_BYTES:
        raise InputError(
            f"file is {size / 2**20:.0f} MiB, over the {MAX_FILE_BYTES // 2**20} MiB limit",
            fix=f"trees are limited to {MAX_NODES} nodes",
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read tree file ({exc})") from None
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"not valid JSON ({exc.msg})",
            where=f"{exc.lineno}:{exc.colno}",
            fix="the file may be truncated; regenerate it",
        ) from None
    except ValueError as exc:  # NaN / Infinity literals
        raise InputError(str(exc), fix="thresholds must be finite numbers") from None
    if not isinstance(doc, dict):
        raise InputError("expected a JSON object at the top level")
    if doc.get("format") != FORMAT:
        raise InputError(f"not an {FORMAT} file (format = {doc.get('format')!r})", where="format")
    version = doc.get("format_version")
    if version != FORMAT_VERSION:
        raise InputError(
            f"unknown format version {version!r}",
            where="format_version",
            fix=f"this xain-verify reads version {FORMAT_VERSION}; upgrade xain-verify",
        )
    meta = doc.get("schema")
    if not isinstance(meta, dict) or not isinstance(meta.get("name"), str):
        raise InputError("missing schema name", where="schema.name")
    schema = load_schema(schema if schema is not None else meta["name"])
    if meta.get("hash") != schema.hash:
        raise InputError(
            f"schema hash {meta.get('hash')} does not match schema {schema.name!r} ({schema.hash})",
            where="schema.hash",
            fix="the tree was made for another version of the schema; re-import it",
        )
    for key, expected in (
        ("feature_names", schema.feature_names),
        ("action_names", schema.action_names),
    ):
        got = doc.get(key)
        if not isinstance(got, list):
            raise InputError(f"missing {key}", where=key)
        if got != expected:
            what = "features" if key == "feature_names" else "actions"
            if len(got) != len(expected):
                problem = f"{len(got)} {what}, but schema {schema.name!r} has {len(expected)}"
            else:
                k = next(i for i, (a, b) in enumerate(zip(got, expected, strict=True)) if a != b)
                problem = f"{got[k]!r} where schema {schema.name!r} has {expected[k]!r}"
            raise InputError(
                problem, where=key, fix=f"the tree does not fit schema {schema.name!r}"
            )
    nodes = doc.get("nodes")
    if not isinstance(nodes, dict):
        raise InputError("missing node arrays", where="nodes")
    arrays = {}
    for key in ("left", "right", "feature", "threshold", "action"):
        values = nodes.get(key)
        if not isinstance(values, list):
            raise InputError("expected an array", where=f"nodes.{key}")
        if len(values) > MAX_NODES:
            raise InputError(
                f"{len(values)} nodes is more than the limit of {MAX_NODES}", where=f"nodes.{key}"
            )
        kind = float if key == "threshold" else int
        try:
            arr = np.array(values, dtype=np.float64 if kind is float else np.int64)
        except (TypeError, ValueError, OverflowError):
            bad = next((i for i, v in enumerate(values) if not _is_number(v, kind)), 0)
            raise InputError(
                f"entry {values[bad]!r} is not a number", where=f"nodes.{key}[{bad}]"
            ) from None
        if kind is int and not all(type(v) is int for v in values):
            bad = next(i for i, v in enumerate(values) if type(v) is not int)
            raise InputError(
                f"entry {values[bad]!r} is not an integer", where=f"nodes.{key}[{bad}]"
            )
        arrays[key] = arr
    provenance = doc.get("provenance", {})
    if not isinstance(provenance, dict):
        raise InputError("expected an object", where="provenance")
    tree = cls(schema=schema, provenance=provenance, **arrays)
    stored = doc.get("content_hash")
    actual = tree.content_hash
    if stored != actual:
        raise InputError(
            f"content hash {stored} does not match the content ({actual})",
            where="content_hash",
            fix="the file was changed after it was written; regenerate it",
        )
    return tree


def _reject_constant(name: str):
    raise ValueError(f"{name} is not allowed in a tree file")


def _is_number(v, kind) -> bool:
    if isinstance(v, bool):
        return False
    return isinstance(v, (int, float)) if kind is float else isinstance(v, int)
