"""The ONNX export (``ai.onnx.ml`` TreeEnsembleClassifier) and its reader.

Built with the ``onnx`` package's helper API rather than skl2onnx. The
model is written straight from the node arrays the C header is written
from (:func:`~xain_verify.deploy._routing.routing`), with the float32
threshold the tree compares against (the largest float32 ``<=`` the float64
threshold), not from a scikit-learn model two conversions away; the
attributes are laid out by this module, deterministically, so that
:func:`read_onnx` can require a model to be byte for byte what
:func:`to_onnx` writes; and ``onnx`` alone is a lighter dependency than
skl2onnx and its converters. skl2onnx 1.20 rounds the thresholds the same
way (floor, not nearest); a test runs its model on the same states as a
cross-check.

Why TreeEnsembleClassifier is exact under onnxruntime: for a float input,
onnxruntime keeps ``nodes_values`` as float32 and tests ``x <= value`` in
float32 (``BRANCH_LEQ``); NaN goes to the false branch
(``nodes_missing_value_tracks_true`` is not set), as in C. Each leaf gets a
weight for *every* action, 1 for its own and 0 for the others: with a weight
for its own action only, onnxruntime's two-class shortcut labels every state
with class 1 (measured with onnxruntime 1.32; ``tests/deploy`` covers a
two-action schema). The label output is then the leaf's action.

The model: input ``obs`` (float32, ``[N, n_features]``), outputs ``action``
(int64, ``[N]``) and ``scores`` (float32, ``[N, n_actions]``, one-hot).
``metadata_props`` carry the format, the tree, schema and certificate hashes
and the tool version (keys ``xain.*``). :func:`read_onnx` reads the arrays
back and requires the model to be byte for byte what :func:`to_onnx` writes
for them.
"""

from __future__ import annotations

import numpy as np

from .._limits import MAX_NODES
from ..exceptions import InputError
from ._identity import Identity
from ._routing import Routing, checked

FORMAT = "xain-onnx"
FORMAT_VERSION = 1
#: ai.onnx.ml opset of TreeEnsembleClassifier (deprecated from opset 5 in favour of
#: TreeEnsemble, which runtimes older than onnxruntime 1.20 lack), and the IR version:
#: both chosen so that runtimes on robots a few years old load the model.
ML_OPSET = 3
IR_VERSION = 8

_META = ("format", "format_version", "tree_hash", "schema_name", "schema_hash",
         "certificate_hash", "tool_version")  # fmt: skip


def to_onnx(routing: Routing, identity: Identity, schema) -> bytes:
    """The serialized ONNX model for ``routing`` (see the module docstring)."""
    from onnx import TensorProto, helper

    n = routing.node_count
    leaf = routing.is_leaf
    leaves = np.flatnonzero(leaf)
    na = schema.n_actions
    nodes = helper.make_node(
        "TreeEnsembleClassifier",
        ["obs"],
        ["action", "scores"],
        domain="ai.onnx.ml",
        name="xain_policy",
        classlabels_int64s=list(range(na)),
        nodes_treeids=[0] * n,
        nodes_nodeids=list(range(n)),
        nodes_featureids=np.where(leaf, 0, routing.feature).tolist(),
        nodes_values=[float(v) for v in routing.threshold],
        nodes_modes=["LEAF" if x else "BRANCH_LEQ" for x in leaf],
        nodes_truenodeids=np.where(leaf, 0, routing.left).tolist(),
        nodes_falsenodeids=np.where(leaf, 0, routing.right).tolist(),
        class_treeids=[0] * (leaves.size * na),
        class_nodeids=np.repeat(leaves, na).tolist(),
        class_ids=np.tile(np.arange(na), leaves.size).tolist(),
        class_weights=(
            (np.tile(np.arange(na), leaves.size) == np.repeat(routing.action[leaves], na))
            .astype(np.float32)
            .tolist()
        ),
        post_transform="NONE",
    )
    graph = helper.make_graph(
        [nodes],
        "xain_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", schema.n_features])],
        [
            helper.make_tensor_value_info("action", TensorProto.INT64, ["N"]),
            helper.make_tensor_value_info("scores", TensorProto.FLOAT, ["N", na]),
        ],
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("ai.onnx.ml", ML_OPSET)],
        ir_version=IR_VERSION,
        producer_name="xain-verify",
        producer_version=identity.tool_version,
        doc_string=f"decision-tree policy {identity.tree_hash} over schema "
        f"{identity.schema_name}; verify with `xain-verify verify-export MODEL TREE`",
    )
    values = {
        "format": FORMAT,
        "format_version": str(FORMAT_VERSION),
        "tree_hash": identity.tree_hash,
        "schema_name": identity.schema_name,
        "schema_hash": identity.schema_hash,
        "certificate_hash": identity.certificate_hash,
        "tool_version": identity.tool_version,
    }
    helper.set_model_props(model, {f"xain.{k}": values[k] for k in _META})
    return model.SerializeToString()


def is_onnx_export(data: bytes) -> bool:
    """Whether ``data`` parses as an ONNX model whose metadata says it is an xain export."""
    try:
        model = _parse(data)
    except InputError:
        return False
    return {p.key: p.value for p in model.metadata_props}.get("xain.format") == FORMAT


def _parse(data: bytes):
    import onnx
    from google.protobuf.message import DecodeError

    try:
        model = onnx.ModelProto()
        model.ParseFromString(data)  # parses only: no external data is followed
    except (DecodeError, ValueError, RuntimeError) as exc:
        raise InputError(f"not an ONNX model ({str(exc)[:80]})") from None
    return model


def read_onnx(data: bytes, *, n_features: int, n_actions: int) -> tuple[Routing, Identity]:
    """Read a model written by :func:`to_onnx`: its node arrays and identity.

    Raises
    ------
    InputError
        Bytes that are not such a model, or arrays that do not form a tree.
    """
    model = _parse(data)
    meta = {p.key: p.value for p in model.metadata_props}
    if meta.get("xain.format") != FORMAT or meta.get("xain.format_version") != str(FORMAT_VERSION):
        raise InputError(
            f"not an {FORMAT} version {FORMAT_VERSION} model",
            where="metadata_props.xain.format",
            fix="export the tree with this xain-verify (export --to onnx)",
        )
    missing = [k for k in _META if f"xain.{k}" not in meta]
    if missing:
        raise InputError("missing", where=f"metadata_props.xain.{missing[0]}")
    ident = Identity(**{k: meta[f"xain.{k}"] for k in _META[2:]})
    graph = model.graph
    if len(graph.node) != 1 or graph.node[0].op_type != "TreeEnsembleClassifier":
        raise InputError("the graph is not one TreeEnsembleClassifier", where="graph.node")
    from onnx import helper

    attrs = {a.name: helper.get_attribute_value(a) for a in graph.node[0].attribute}
    try:
        n = len(attrs["nodes_nodeids"])
        if not 1 <= n <= MAX_NODES:
            raise InputError(f"{n} nodes is outside 1..{MAX_NODES}", where="nodes_nodeids")
        if list(attrs["nodes_nodeids"]) != list(range(n)) or set(attrs["nodes_treeids"]) != {0}:
            raise InputError("nodes are not one tree in node order", where="nodes_nodeids")
        if attrs["classlabels_int64s"] != list(range(n_actions)):
            raise InputError(
                f"class labels are not the schema's {n_actions} actions",
                where="classlabels_int64s",
            )
        modes = [m.decode() if isinstance(m, bytes) else m for m in attrs["nodes_modes"]]
        leaf = np.array([m == "LEAF" for m in modes])
        if not all(m in ("LEAF", "BRANCH_LEQ") for m in modes):
            raise InputError("a node mode is not BRANCH_LEQ or LEAF", where="nodes_modes")
        left = np.where(leaf, -1, np.array(attrs["nodes_truenodeids"], dtype=np.int64))
        right = np.where(leaf, -1, np.array(attrs["nodes_falsenodeids"], dtype=np.int64))
        feature = np.array(attrs["nodes_featureids"], dtype=np.int64)
        threshold = np.array(attrs["nodes_values"], dtype=np.float32)
        action = np.full(n, -1, dtype=np.int64)
        weights = np.array(attrs["class_weights"], dtype=np.float32)
        won = weights == 1
        action[np.array(attrs["class_nodeids"], dtype=np.int64)[won]] = np.array(
            attrs["class_ids"], dtype=np.int64
        )[won]
    except KeyError as exc:
        raise InputError(
            "missing attribute", where=f"TreeEnsembleClassifier.{exc.args[0]}"
        ) from None
    except (ValueError, IndexError, TypeError, OverflowError) as exc:
        raise InputError(
            f"malformed attributes ({str(exc)[:80]})", where="TreeEnsembleClassifier"
        ) from None
    if len({feature.size, threshold.size, left.size, right.size}) != 1:
        raise InputError("node attributes have different lengths", where="TreeEnsembleClassifier")
    return checked(left, right, feature, threshold, action, n_features=n_features,
                   n_actions=n_actions), ident  # fmt: skip


def onnx_runner(data: bytes):
    """A function ``run(X) -> actions`` over an onnxruntime session of the model bytes."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(data, options, providers=["CPUExecutionProvider"])

    def run(X) -> np.ndarray:
        return session.run(["action"], {"obs": np.ascontiguousarray(X, dtype=np.float32)})[0]

    return run
