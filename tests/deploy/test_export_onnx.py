"""The ONNX model: run in onnxruntime, it routes like the tree on every test state."""

import numpy as np
import pytest
from support import random_tree, run_cli, shipped_trees, two_action_schema

from xain_verify import TreePolicy
from xain_verify._io import file_sha256
from xain_verify.deploy import equivalence_states, export_onnx, verify_export

onnx = pytest.importorskip("onnx", reason="onnx is not installed (xain-verify[deploy])")
ort = pytest.importorskip(
    "onnxruntime", reason="onnxruntime is not installed (xain-verify[deploy])"
)


def _verify(tmp_path, tree, data, **kw):
    path = tmp_path / "policy.onnx"
    path.write_bytes(data)
    return verify_export(path, tree, **kw)


@pytest.mark.parametrize("path", shipped_trees(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_trees_route_like_the_tree(tmp_path, path):
    tree = TreePolicy.load(path)
    result = _verify(tmp_path, tree, export_onnx(tree))
    assert result.verified, result.changes
    assert result.kind == "onnx" and result.runner.startswith("onnxruntime")
    assert result.states["random"] == 100_000
    assert result.states["threshold neighbours"] == 2 * (tree.node_count - tree.n_leaves)


@pytest.mark.parametrize("n_internal", [0, 1, 300, 2000, 10_000])
def test_random_trees_up_to_20k_nodes(tmp_path, crowdnav, n_internal):
    tree = random_tree(crowdnav, n_internal, seed=n_internal + 7)
    result = _verify(tmp_path, tree, export_onnx(tree), n_random=20_000)
    assert result.verified, result.changes


def test_two_actions(tmp_path):
    # onnxruntime's two-class shortcut: a weight for each leaf's own class only would label
    # every state 1; the export gives every leaf a weight for every class.
    for seed in range(4):
        tree = random_tree(two_action_schema(), 200, seed=seed)
        assert _verify(tmp_path, tree, export_onnx(tree), n_random=5000).verified
    one = TreePolicy(schema=two_action_schema(), left=[-1], right=[-1], feature=[-1],
                     threshold=[0.0], action=[0])  # fmt: skip
    assert _verify(tmp_path, one, export_onnx(one), n_random=100).verified


def test_model_is_valid_and_carries_the_hashes(tmp_path):
    tree_path = "trees/examples/handbuilt_repaired.json"
    tree = TreePolicy.load(tree_path)
    cert = tmp_path / "cert.json"
    assert run_cli("check", tree_path, "--certificate", cert)[0] == 0
    model = onnx.load_model_from_string(export_onnx(tree, certificate=cert))
    onnx.checker.check_model(model, full_check=True)
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["xain.tree_hash"] == tree.content_hash
    assert meta["xain.schema_name"] == "crowdnav"
    assert meta["xain.schema_hash"] == tree.schema.hash
    assert meta["xain.certificate_hash"] == file_sha256(cert)
    node = model.graph.node[0]
    assert (node.domain, node.op_type) == ("ai.onnx.ml", "TreeEnsembleClassifier")
    modes = next(a for a in node.attribute if a.name == "nodes_modes").strings
    assert set(modes) == {b"BRANCH_LEQ", b"LEAF"}


def test_skl2onnx_agrees(tmp_path, crowdnav):
    """An independent converter (skl2onnx, from the scikit-learn model) routes the same."""
    skl2onnx = pytest.importorskip("skl2onnx")
    from skl2onnx.common.data_types import FloatTensorType

    from xain_verify.model import to_sklearn

    tree = random_tree(crowdnav, 500, seed=2)
    model = skl2onnx.convert_sklearn(
        to_sklearn(tree),
        initial_types=[("obs", FloatTensorType([None, 213]))],
        options={"zipmap": False},
    )
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    X = np.concatenate(list(equivalence_states(tree, n_random=1000).values()))
    assert (sess.run(None, {"obs": X})[0] == tree.predict(X)).all()
    # On these states rounding each threshold to the nearest float32 would not be exact.
    nearest = np.float32(tree.threshold)
    assert (nearest != tree.threshold32)[~tree.is_leaf].any()


def _tampered(data: bytes, node: int, value: float) -> bytes:
    model = onnx.load_model_from_string(data)
    attr = next(a for a in model.graph.node[0].attribute if a.name == "nodes_values")
    attr.floats[node] = value
    return model.SerializeToString()


def test_tamper_one_ulp_names_the_node(tmp_path):
    path = "trees/crowdnav/xain.json"
    tree = TreePolicy.load(path)
    node = int(np.flatnonzero(~tree.is_leaf)[500])
    t = tree.threshold32[node]
    down = np.nextafter(t, np.float32(-np.inf))
    model = tmp_path / "tampered.onnx"
    model.write_bytes(_tampered(export_onnx(tree), node, float(down)))
    code, out, err = run_cli("verify-export", model, path, "--random", "1000")
    assert code == 1 and err == ""
    assert f"differs: node {node}: threshold" in out and "(1 ulp below)" in out


def test_other_changes_are_refused(tmp_path):
    path = "trees/examples/handbuilt.json"
    tree = TreePolicy.load(path)
    model = onnx.load_model_from_string(export_onnx(tree))
    model.graph.node[0].attribute.append(
        onnx.helper.make_attribute("nodes_missing_value_tracks_true", [1] * tree.node_count)
    )
    bad = tmp_path / "edited.onnx"
    bad.write_bytes(model.SerializeToString())
    code, out, err = run_cli("verify-export", bad, path)
    assert code == 2 and out == "" and "not as export --to onnx writes it" in err
    # An ONNX model that is not an export.
    model.ClearField("metadata_props")
    bad.write_bytes(model.SerializeToString())
    code, _, err = run_cli("verify-export", bad, path)
    assert code == 2 and "not an xain-verify export" in err


def test_cli_export_onnx(tmp_path):
    out = tmp_path / "tree.onnx"
    code, stdout, _ = run_cli("export", "trees/examples/handbuilt.json", "--to", "onnx", "-o", out)
    assert code == 0 and "wrote" in stdout
    code, stdout, _ = run_cli("verify-export", out, "trees/examples/handbuilt.json")
    assert code == 0 and "verified:" in stdout and "onnxruntime" in stdout
