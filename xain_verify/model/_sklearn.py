"""Faithful conversion between scikit-learn's ``DecisionTreeClassifier`` and :class:`TreePolicy`.

Loading a model file is where untrusted bytes meet the toolkit, so:

* ``.skops`` files are read with :func:`skops.io.load`, trusting exactly one
  type, ``sklearn.tree._tree.Tree``. skops flags it because scikit-learn indexes
  its node arrays without bounds checks; we never call scikit-learn on the
  loaded object: its arrays are copied into a :class:`TreePolicy`, which
  validates every index before use. Any other type skops reports is refused.
* joblib / pickle files execute code when loaded, so they are read only with
  an explicit ``trust_pickle=True`` (``--trust-pickle`` on the command line).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .._io import read_input
from .._limits import MAX_MODEL_BYTES
from .._version import __version__
from ..exceptions import InputError
from ._schema import Schema, load_schema
from ._tree import TreePolicy

__all__ = ["from_sklearn", "load_sklearn_model", "to_sklearn"]

_TREE_TYPE = "sklearn.tree._tree.Tree"
_PICKLE_SUFFIXES = {".joblib", ".pkl", ".pickle"}


def load_sklearn_model(path: str | os.PathLike[str], *, trust_pickle: bool = False):
    """Load a fitted ``DecisionTreeClassifier`` from a skops, joblib or pickle file.

    Parameters
    ----------
    path : path-like
        A ``.skops`` file, or a ``.joblib`` / ``.pkl`` / ``.pickle`` file.
    trust_pickle : bool, default=False
        Allow joblib/pickle files. They run arbitrary code when loaded: only
        for files you made yourself.

    Raises
    ------
    InputError
        If the file cannot be read safely or does not hold a decision tree classifier.
    """
    from sklearn.tree import DecisionTreeClassifier

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".skops":
        model = _load_skops(path, read_input(path, kind="model", max_bytes=MAX_MODEL_BYTES))
    elif suffix in _PICKLE_SUFFIXES:
        if not trust_pickle:
            raise InputError(
                "refusing to unpickle a model file: loading a pickle runs the code inside it",
                path=path,
                fix="save the model with skops.io.dump, or pass --trust-pickle if you made this file",
            )
        import io

        import joblib  # scikit-learn depends on it

        data = read_input(path, kind="model", max_bytes=MAX_MODEL_BYTES)
        try:
            model = joblib.load(io.BytesIO(data))
        except Exception as exc:
            raise InputError(f"cannot unpickle ({type(exc).__name__}: {exc})", path=path) from None
    else:
        raise InputError(
            f"unknown model file type {suffix!r}",
            path=path,
            fix="use a .skops file (or .joblib/.pkl with --trust-pickle)",
        )
    if not isinstance(model, DecisionTreeClassifier):
        raise InputError(
            f"expected a DecisionTreeClassifier, found {type(model).__name__}",
            path=path,
        )
    if not hasattr(model, "tree_"):
        raise InputError("the DecisionTreeClassifier is not fitted", path=path)
    return model


def _load_skops(path: Path, data: bytes):
    import skops.io as sio

    try:
        untrusted = sio.get_untrusted_types(data=data)
    except Exception as exc:
        raise InputError(
            f"not a readable skops file ({type(exc).__name__}: {exc})", path=path
        ) from None
    others = [t for t in untrusted if t != _TREE_TYPE]
    if others:
        raise InputError(
            f"the skops file holds types that are not a plain decision tree: {', '.join(others)}",
            path=path,
            fix="export only the DecisionTreeClassifier",
        )
    try:
        return sio.loads(data, trusted=[t for t in untrusted if t == _TREE_TYPE])
    except Exception as exc:
        raise InputError(
            f"cannot load skops file ({type(exc).__name__}: {exc})", path=path
        ) from None


def from_sklearn(
    estimator,
    *,
    schema: Schema | str,
    provenance: dict | None = None,
) -> TreePolicy:
    """Convert a fitted ``DecisionTreeClassifier`` to a :class:`TreePolicy`.

    The leaf action is ``classes_[argmax(value)]``, exactly what the
    estimator's ``predict`` returns. ``classes_`` must be action indices of the
    schema, or action names.

    Raises
    ------
    InputError
        If the estimator's features or classes do not fit the schema.
    """
    schema = load_schema(schema)
    tree = estimator.tree_
    if tree.n_outputs != 1:
        raise InputError(f"multi-output trees are not supported ({tree.n_outputs} outputs)")
    n_in = int(getattr(estimator, "n_features_in_", tree.n_features))
    if n_in != schema.n_features:
        raise InputError(
            f"the model has {n_in} features, schema {schema.name!r} has {schema.n_features}",
            fix="import with the schema the model was trained for (-s)",
        )
    names = getattr(estimator, "feature_names_in_", None)
    if names is not None and list(names) != schema.feature_names:
        raise InputError(
            f"the model's feature names do not match schema {schema.name!r}",
            fix="train on states in the schema's feature order",
        )
    actions = _class_actions(np.asarray(estimator.classes_), schema)
    leaf_class = tree.value[:, 0, :].argmax(axis=1)
    # Our leaf marker is -1 for children, feature and action alike.
    info = {
        "method": "import",
        "source": "scikit-learn DecisionTreeClassifier",
        "sklearn_version": _sklearn_version(),
        "tool_version": __version__,
        "parameters": _json_params(estimator.get_params()),
    }
    info.update(provenance or {})
    return TreePolicy(
        schema=schema,
        left=tree.children_left,
        right=tree.children_right,
        feature=tree.feature,
        threshold=tree.threshold,
        action=actions[leaf_class],
        provenance=info,
    )


def _class_actions(classes: np.ndarray, schema: Schema) -> np.ndarray:
    if classes.dtype.kind in "US" or classes.dtype == object:
        try:
            return np.array([schema.action_index(str(c)) for c in classes], dtype=np.int64)
        except KeyError as exc:
            raise InputError(
                f"class {exc.args[0]}", fix="classes must be action names or indices"
            ) from None
    if classes.dtype.kind not in "iu" and not np.all(np.mod(classes, 1) == 0):
        raise InputError(f"classes {classes.tolist()} are not action indices")
    actions = classes.astype(np.int64)
    bad = actions[(actions < 0) | (actions >= schema.n_actions)]
    if bad.size:
        raise InputError(
            f"class {bad[0]} is not an action of schema {schema.name!r} (0..{schema.n_actions - 1})"
        )
    return actions


def to_sklearn(policy: TreePolicy):
    """A fitted ``DecisionTreeClassifier`` whose ``predict`` equals ``policy.predict``.

    ``classes_`` are all the schema's action indices; each leaf's value is the
    one-hot vector of its action.
    """
    from sklearn.tree import DecisionTreeClassifier
    from sklearn.tree._tree import Tree

    schema = policy.schema
    n, nf, na = policy.node_count, schema.n_features, schema.n_actions
    # A fit on one state per action sets every fitted attribute scikit-learn
    # expects; its node storage is then replaced by the policy's.
    est = DecisionTreeClassifier(random_state=0)
    est.fit(np.zeros((na, nf), dtype=np.float32), np.arange(na))
    dtype = est.tree_.__getstate__()["nodes"].dtype
    nodes = np.zeros(n, dtype=dtype)
    leaf = policy.is_leaf
    nodes["left_child"] = policy.left
    nodes["right_child"] = policy.right
    nodes["feature"] = np.where(leaf, -2, policy.feature)
    nodes["threshold"] = np.where(leaf, -2.0, policy.threshold)
    nodes["n_node_samples"] = 1
    nodes["weighted_n_node_samples"] = 1.0
    values = np.zeros((n, 1, na))
    values[np.flatnonzero(leaf), 0, policy.action[leaf]] = 1.0
    # Internal nodes: a valid distribution, unused by predict.
    values[np.flatnonzero(~leaf), 0, 0] = 1.0
    tree = Tree(nf, np.array([na], dtype=np.intp), 1)
    tree.__setstate__(
        {"max_depth": policy.max_depth, "node_count": n, "nodes": nodes, "values": values}
    )
    est.tree_ = tree
    return est


def _sklearn_version() -> str:
    import sklearn

    return sklearn.__version__


def _json_params(params: dict) -> dict:
    out = {}
    for key, value in sorted(params.items()):
        try:
            json.dumps(value, allow_nan=False)
        except (TypeError, ValueError):
            value = repr(value)
        out[key] = value
    return out
