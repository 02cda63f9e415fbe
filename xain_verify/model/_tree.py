"""The tree policy: a validated CART tree over a schema, with scikit-learn's routing.

Routing is exactly scikit-learn's: a state is cast to float32, and at an
internal node it goes left when ``float64(x[feature]) <= threshold`` (the
threshold is a float64). Because the input is float32, the set of values that
go left is ``x <= floor_array(threshold)`` (:mod:`xain_verify._float32`); :meth:`TreePolicy.leaf_boxes`
returns, for every leaf, the closed box of float32 states that reach it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .. import _float32
from .._io import atomic_write_text, canonical_json, parse_json, read_input, sha256_hex
from .._limits import MAX_DEPTH, MAX_NODES, MAX_TREE_BYTES
from ..exceptions import InputError
from ._edit import Change, Split, edit
from ._frozen import freeze
from ._schema import Schema, load_schema, registered_schema

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MAX_DEPTH",
    "MAX_NODES",
    "LeafBoxes",
    "TreePolicy",
]

FORMAT = "xain-tree"
FORMAT_VERSION = 1
#: The caps on a tree (xain_verify._limits), under the names this module has always had.

_LEAF = -1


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
        sides are ``-inf`` / ``+inf``; the schema's domain is not applied
        unless asked for (:meth:`TreePolicy.leaf_boxes`).
    empty : ndarray of shape (n_leaves,), bool, or None
        With the domain applied: which boxes are empty (no domain state
        reaches the leaf). None otherwise.
    """

    leaves: np.ndarray
    low: np.ndarray
    high: np.ndarray
    empty: np.ndarray | None = None


#: The constructor fields of a TreePolicy, in order (see :meth:`TreePolicy.replace`).
_FIELDS = ("schema", "left", "right", "feature", "threshold", "action", "provenance")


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

    Examples
    --------
    Three nodes over the shipped ``crowdnav`` schema: stop within 1.5 m of the
    goal, else go forward.

    >>> import numpy as np
    >>> from xain_verify import TreePolicy
    >>> tree = TreePolicy(schema="crowdnav", left=[1, -1, -1], right=[2, -1, -1],
    ...                   feature=[0, -1, -1], threshold=[1.5, 0, 0], action=[-1, 3, 2])
    >>> tree.node_count, tree.n_leaves, tree.max_depth
    (3, 2, 1)
    >>> X = np.zeros((2, tree.schema.n_features), dtype=np.float32)
    >>> X[:, 0] = [1.0, 4.0]  # goal_dist
    >>> [tree.schema.action_names[a] for a in tree.predict(X)]
    ['stop', 'forward']
    >>> tree.describe_path(1)
    ['goal_dist <= 1.5']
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
        self.provenance = freeze(dict(provenance or {}))  # read-only: the content hash covers it
        self._validate()
        leaf = self.is_leaf
        # Canonical filler at unused slots, so equal trees hash equally.
        self.feature = np.where(leaf, _LEAF, self.feature)
        self.threshold = np.where(leaf, 0.0, self.threshold)
        self.action = np.where(leaf, self.action, _LEAF)
        self._threshold32 = _float32.floor_array(self.threshold)
        self._threshold32.flags.writeable = False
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
        if self.max_depth > MAX_DEPTH:
            deepest = int(np.argmax(self.depths))
            fail(
                f"nodes[{deepest}]",
                f"the tree is {self.max_depth} deep, more than the limit of {MAX_DEPTH}",
                "limit the depth when fitting (max_depth)",
            )

    # ------------------------------------------------------------------ structure
    @property
    def node_count(self) -> int:
        return int(self.left.shape[0])

    @property
    def is_leaf(self) -> np.ndarray:
        return self.left == _LEAF

    @property
    def threshold32(self) -> np.ndarray:
        """The float32 value each internal node compares against (``0.0`` at leaves).

        A state goes left at node ``n`` iff ``float32(x[feature[n]]) <= threshold32[n]``:
        the largest float32 ``<=`` the float64 threshold, so the comparison can be
        made in float32 (what the C and ONNX exports do) with the same outcome.
        """
        return self._threshold32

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

    def leaf_boxes(self, *, domain: bool = False, leaves=None) -> LeafBoxes:
        """The exact float32 box of every leaf; see :class:`LeafBoxes`.

        ``leaves`` (node ids of leaves, in increasing order) limits the walk to
        those leaves' paths; :attr:`LeafBoxes.leaves` is then that array.

        With ``domain=True`` each box is intersected with the schema's domain
        (:meth:`Schema.observation_bounds`), the ends of integral features
        rounded inward to integers, and :attr:`LeafBoxes.empty` is set: the
        boxes every verification query ranges over. Folding the domain into the
        walk is exact (``max`` and ``ceil`` commute) and spares full passes
        over the ``(n_leaves, n_features)`` arrays.
        """
        nf = self.schema.n_features
        if leaves is None:
            leaves = self.leaves
        else:
            leaves = np.asarray(leaves, dtype=np.int64)
            if leaves.size and (
                leaves[0] < 0
                or leaves[-1] >= self.node_count
                or (np.diff(leaves) <= 0).any()
                or not self.is_leaf[leaves].all()
            ):
                raise ValueError("leaves must be increasing node ids of leaves")
        t32 = self._threshold32.astype(np.float64)
        above = _float32.next_up(self._threshold32).astype(np.float64)
        if domain:
            dlo, dhi = (b.astype(np.float64) for b in self.schema.observation_bounds())
            integral = np.asarray(self.schema.integral, dtype=bool)
            dlo[integral], dhi[integral] = np.ceil(dlo[integral]), np.floor(dhi[integral])
            on_int = integral[self.feature]  # internal nodes' features (leaves read garbage)
            t32 = np.where(on_int, np.floor(t32), t32)
            above = np.where(on_int, np.ceil(above), above)
            low = np.empty((leaves.size, nf))
            high = np.empty((leaves.size, nf))
            low[:] = dlo
            high[:] = dhi
            empty = ~(dlo <= dhi).all() | np.zeros(leaves.size, dtype=bool)
        else:
            low = np.full((leaves.size, nf), -np.inf)
            high = np.full((leaves.size, nf), np.inf)
            empty = None
        # Walk every leaf's path upwards at once, one ancestor per step (at most
        # MAX_DEPTH steps), on the rows still below the root: each step tightens
        # one entry of each row (so no index repeats within a step), in place, on
        # flat views (1-D gathers are cheaper than 2-D fancy indexing).
        low_f, high_f = low.reshape(-1), high.reshape(-1)
        base = np.arange(leaves.size) * nf
        c, n = leaves, self.parents[leaves]
        keep = n >= 0
        base, c, n = base[keep], c[keep], n[keep]
        while n.size:
            idx = base + self.feature[n]
            left = self.left[n] == c
            lo_k, hi_k = low_f[idx], high_f[idx]
            hi_k = np.where(left, np.minimum(hi_k, t32[n]), hi_k)
            lo_k = np.where(left, lo_k, np.maximum(lo_k, above[n]))
            high_f[idx], low_f[idx] = hi_k, lo_k
            if empty is not None:
                # An entry is final after its last update: checking the updated entries
                # finds every empty box.
                empty[base[lo_k > hi_k] // nf] = True
            c, n = n, self.parents[n]
            keep = n >= 0
            base, c, n = base[keep], c[keep], n[keep]
        return LeafBoxes(leaves=leaves, low=low, high=high, empty=empty)

    # ------------------------------------------------------------------ editing
    def replace(self, **fields) -> TreePolicy:
        """A new tree with the given constructor fields replaced; the others are this tree's.

        The fields are ``schema``, ``left``, ``right``, ``feature``,
        ``threshold``, ``action`` and ``provenance``; the result is validated
        like any tree. The one way to copy a tree (nothing is mutated).

        Examples
        --------
        >>> from xain_verify import TreePolicy
        >>> tree = TreePolicy(schema="crowdnav", left=[1, -1, -1], right=[2, -1, -1],
        ...                   feature=[0, -1, -1], threshold=[1.5, 0, 0], action=[-1, 3, 2])
        >>> renamed = tree.replace(provenance={"method": "hand-built"})
        >>> renamed.provenance, renamed.node_count, tree.provenance
        ({'method': 'hand-built'}, 3, {})
        """
        unknown = sorted(set(fields) - set(_FIELDS))
        if unknown:
            raise TypeError(f"TreePolicy.replace() got unknown fields {unknown}")
        return TreePolicy(**{**{f: getattr(self, f) for f in _FIELDS}, **fields})

    def with_leaf_actions(self, actions, *, method: str = "edit", record=None) -> TreePolicy:
        """A new tree with leaf actions replaced (``{leaf: action index or name}``).

        Nothing is mutated; the new tree's provenance records this tree's
        content hash and every change (:func:`xain_verify.model.edit`).
        """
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
        """``sha256:`` hash of the artifact's content (everything but the hash field).

        Computed once: the node arrays and the provenance are read-only. The
        cache is keyed on the very objects hashed, so an attribute rebound to a
        new value (never done by the package) is hashed afresh.
        """
        key = tuple(getattr(self, f) for f in _FIELDS)
        cached = self.__dict__.get("_content_hash")
        if (
            cached is None
            or len(cached[0]) != len(key)
            or any(a is not b for a, b in zip(cached[0], key, strict=True))
        ):
            cached = (key, self.to_dict()["content_hash"])
            self.__dict__["_content_hash"] = cached
        return cached[1]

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


#: The keys of a tree file, and of its ``schema`` and ``nodes`` objects: all required, no others.
_TOP_KEYS = (
    "format",
    "format_version",
    "schema",
    "feature_names",
    "action_names",
    "nodes",
    "provenance",
    "content_hash",
)
_NODE_KEYS = ("left", "right", "feature", "threshold", "action")


def _exact_keys(obj, keys, where: str) -> dict:
    if not isinstance(obj, dict):
        raise InputError("expected a JSON object", where=where or None)
    for key in obj:
        if key not in keys:
            raise InputError(
                "unknown key",
                where=f"{where}.{key}" if where else key,
                fix=f"a tree file has exactly {', '.join(keys)}",
            )
    for key in keys:
        if key not in obj:
            raise InputError("missing key", where=f"{where}.{key}" if where else key)
    return obj


def _typed(value, kind, where: str):
    """``value`` if its JSON type is exactly ``kind`` (``1.0`` is not an int, ``true`` not a number)."""
    if type(value) is not kind:
        name = {int: "an integer", float: "a number with a point", str: "a string"}[kind]
        raise InputError(f"expected {name}, got {json.dumps(value)[:40]}", where=where)
    return value


def _node_array(values, key: str) -> np.ndarray:
    where = f"nodes.{key}"
    if not isinstance(values, list):
        raise InputError("expected an array", where=where)
    if len(values) > MAX_NODES:
        raise InputError(f"{len(values)} nodes is more than the limit of {MAX_NODES}", where=where)
    kind = float if key == "threshold" else int
    bad = next((i for i, v in enumerate(values) if type(v) is not kind), None)
    if bad is not None:
        _typed(values[bad], kind, f"{where}[{bad}]")
    try:
        return np.array(values, dtype=np.float64 if kind is float else np.int64)
    except OverflowError:
        bad = next(i for i, v in enumerate(values) if abs(v) >= 2**63)
        raise InputError(f"entry {values[bad]} is out of range", where=f"{where}[{bad}]") from None


def _load(cls, path: Path, schema) -> TreePolicy:
    data = read_input(path, kind="tree", max_bytes=MAX_TREE_BYTES)
    doc = _exact_keys(parse_json(data), _TOP_KEYS, "")
    if doc["format"] != FORMAT:
        raise InputError(
            f"not an {FORMAT} file (format = {json.dumps(doc['format'])[:40]})", where="format"
        )
    version = doc["format_version"]
    if type(version) is not int or version != FORMAT_VERSION:
        raise InputError(
            f"unknown format version {json.dumps(version)[:40]}",
            where="format_version",
            fix=f"this xain-verify reads version {FORMAT_VERSION} (the integer); upgrade xain-verify",
        )
    meta = _exact_keys(doc["schema"], ("name", "hash"), "schema")
    name = _typed(meta["name"], str, "schema.name")
    stored_hash = _typed(meta["hash"], str, "schema.hash")
    if schema is not None:  # chosen by the caller (-s/--schema FILE)
        schema = load_schema(schema)
    else:  # named by the file: a registered name only, never a path
        try:
            schema = registered_schema(name)
        except InputError as exc:
            raise exc.located(where="schema.name") from None
    if stored_hash != schema.hash:
        raise InputError(
            f"schema hash {stored_hash} does not match schema {schema.name!r} ({schema.hash})",
            where="schema.hash",
            fix="the tree was made for another version of the schema; re-import it",
        )
    for key, expected in (
        ("feature_names", schema.feature_names),
        ("action_names", schema.action_names),
    ):
        got = doc[key]
        if not isinstance(got, list):
            raise InputError("expected an array", where=key)
        if got != expected:
            what = "features" if key == "feature_names" else "actions"
            if len(got) != len(expected):
                problem = f"{len(got)} {what}, but schema {schema.name!r} has {len(expected)}"
            else:
                k = next(i for i, (a, b) in enumerate(zip(got, expected, strict=True)) if a != b)
                problem = (
                    f"{json.dumps(got[k])[:40]} where schema {schema.name!r} has {expected[k]!r}"
                )
            raise InputError(
                problem, where=key, fix=f"the tree does not fit schema {schema.name!r}"
            )
    nodes = _exact_keys(doc["nodes"], _NODE_KEYS, "nodes")
    arrays = {key: _node_array(nodes[key], key) for key in _NODE_KEYS}
    provenance = doc["provenance"]
    if not isinstance(provenance, dict):
        raise InputError("expected an object", where="provenance")
    stored = _typed(doc["content_hash"], str, "content_hash")
    tree = cls(schema=schema, provenance=provenance, **arrays)
    # The file must already be in canonical form: the filler of unused slots is
    # part of what the hash covers, so junk there is refused, not normalised.
    for key, filler, unused in (
        ("feature", _LEAF, tree.is_leaf),
        ("threshold", 0.0, tree.is_leaf),
        ("action", _LEAF, ~tree.is_leaf),
    ):
        arr = arrays[key]
        off = arr != filler
        if key == "threshold":
            off |= np.signbit(arr)  # -0.0 == 0.0, but it serialises differently
        bad = np.flatnonzero(unused & off)
        if bad.size:
            kind = "a leaf" if key != "action" else "an internal node"
            raise InputError(
                f"{kind} has {key} {arr[bad[0]].item()!r}; the canonical value is {filler!r}",
                where=f"nodes.{key}[{bad[0]}]",
                fix="regenerate the file with xain-verify",
            )
    actual = tree.content_hash
    if stored != actual:
        raise InputError(
            f"content hash {stored[:80]} does not match the content ({actual})",
            where="content_hash",
            fix="the file was changed after it was written; regenerate it",
        )
    return tree
