import json
import pickle
import shutil
import subprocess

import numpy as np
import pytest
import skops.io as sio
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from support import REPO, run_cli

from xain_verify import TreePolicy, load_schema

EXAMPLE = REPO / "trees" / "examples" / "handbuilt.json"


@pytest.fixture()
def skops_model(tmp_path, fitted_tree):
    clf, _ = fitted_tree
    path = tmp_path / "model.skops"
    sio.dump(clf, path)
    return clf, path


def test_import_skops_predicts_like_sklearn(tmp_path, skops_model, crowdnav):
    clf, path = skops_model
    out = tmp_path / "tree.json"
    code, stdout, err = run_cli("import", path, "-s", "crowdnav", "-o", out)
    assert code == 0, err
    assert f"wrote {out}" in stdout
    policy = TreePolicy.load(out)
    X = crowdnav.sample(100_000, random_state=5)
    assert np.array_equal(policy.predict(X), clf.predict(X))
    prov = policy.provenance
    assert prov["method"] == "import" and prov["model_file"] == "model.skops"
    assert prov["model_sha256"].startswith("sha256:")
    assert prov["parameters"]["max_leaf_nodes"] == 400


def test_pickle_needs_explicit_trust(tmp_path, fitted_tree):
    clf, _ = fitted_tree
    path = tmp_path / "model.pkl"
    path.write_bytes(pickle.dumps(clf))
    out = tmp_path / "tree.json"
    code, _, err = run_cli("import", path, "-s", "crowdnav", "-o", out)
    assert code == 2
    assert "refusing to unpickle" in err and "--trust-pickle" in err
    assert not out.exists()
    code, _, err = run_cli("import", path, "-s", "crowdnav", "-o", out, "--trust-pickle")
    assert code == 0, err
    assert out.exists()


def test_skops_file_with_other_types_is_refused(tmp_path, crowdnav):
    from sklearn.tree import DecisionTreeClassifier

    X = crowdnav.sample(200, random_state=0)
    model = make_pipeline(StandardScaler(), DecisionTreeClassifier()).fit(X, X[:, 0] > 5)
    path = tmp_path / "pipe.skops"
    sio.dump(model, path)
    code, _, err = run_cli("import", path, "-s", "crowdnav", "-o", tmp_path / "t.json")
    assert code == 2
    assert "expected a DecisionTreeClassifier, found Pipeline" in err


def test_import_with_the_wrong_schema(tmp_path, crowdnav):
    from sklearn.tree import DecisionTreeClassifier

    X = np.random.default_rng(0).random((100, 5))
    path = tmp_path / "small.skops"
    sio.dump(DecisionTreeClassifier().fit(X, X[:, 0] > 0.5), path)
    code, _, err = run_cli("import", path, "-s", "crowdnav", "-o", tmp_path / "t.json")
    assert code == 2
    assert "small.skops: the model has 5 features, schema 'crowdnav' has 213" in err


def test_show_shipped_example():
    code, out, err = run_cli("show", EXAMPLE)
    assert code == 0, err
    policy = TreePolicy.load(EXAMPLE)
    assert f"nodes      {policy.node_count} ({policy.n_leaves} leaves)" in out
    assert policy.content_hash in out
    assert "provenance" in out and "hand-built" in out
    code, out, _ = run_cli("show", EXAMPLE, "--json")
    info = json.loads(out)
    assert info["nodes"] == policy.node_count
    assert sum(info["actions"].values()) == policy.n_leaves


def test_export_text_names_features_and_actions():
    code, out, err = run_cli("export", EXAMPLE, "--to", "text")
    assert code == 0, err
    policy = TreePolicy.load(EXAMPLE)
    lines = out.splitlines()
    assert len(lines) == policy.node_count + (policy.node_count - policy.n_leaves)
    assert lines[0].startswith("|--- occ[t]")
    leaf_lines = [ln for ln in lines if "action:" in ln]
    assert len(leaf_lines) == policy.n_leaves
    names = policy.schema.action_names
    for node in policy.leaves:
        assert any(
            ln.endswith(f"action: {names[policy.action[node]]}  [node {node}]") for ln in leaf_lines
        )


def test_export_dot_renders_with_graphviz(tmp_path):
    out = tmp_path / "tree.dot"
    code, _, err = run_cli("export", EXAMPLE, "--to", "dot", "-o", out)
    assert code == 0, err
    text = out.read_text()
    policy = TreePolicy.load(EXAMPLE)
    assert text.startswith("digraph tree {") and text.rstrip().endswith("}")
    assert text.count("->") == 2 * (policy.node_count - policy.n_leaves)
    if shutil.which("dot") is None:
        pytest.skip("graphviz is not installed (.ci/run installs it)")
    png = tmp_path / "tree.png"
    subprocess.run(["dot", "-Tpng", str(out), "-o", str(png)], check=True)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_export_sklearn_round_trip(tmp_path):
    out = tmp_path / "tree.skops"
    code, _, err = run_cli("export", EXAMPLE, "--to", "sklearn", "-o", out)
    assert code == 0, err
    back = tmp_path / "back.json"
    code, _, err = run_cli("import", out, "-s", "crowdnav", "-o", back)
    assert code == 0, err
    schema = load_schema("crowdnav")
    X = schema.sample(50_000, random_state=6)
    assert np.array_equal(TreePolicy.load(back).predict(X), TreePolicy.load(EXAMPLE).predict(X))


def test_usage_errors_exit_2(tmp_path):
    code, _, err = run_cli("export", EXAMPLE, "--to", "sklearn")
    assert code == 2 and "give -o FILE.skops" in err
    code, _, err = run_cli("frobnicate")
    assert code == 2 and "invalid choice" in err
    code, _, err = run_cli("export", EXAMPLE, "-o", tmp_path / "missing" / "t.txt")
    assert code == 2 and "the folder of -o does not exist" in err


def test_readme_synopsis_lists_every_option_of_every_command():
    """The `### xain-verify CMD ...` heading of each command names all its options."""
    import re

    from support import REPO

    from xain_verify.cli import build_parser

    readme = (REPO / "README.md").read_text()
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name, parser in sub.choices.items():
        m = re.search(rf"^### `xain-verify {name}( [^\n]*)?`$", readme, re.M)
        assert m, f"no synopsis heading for {name}"
        for action in parser._actions:
            if action.help == "==SUPPRESS==" or "-h" in action.option_strings:
                continue
            if action.option_strings:
                heading = m.group(0)
                assert any(re.search(rf"{f}\b", heading) for f in action.option_strings), (
                    f"{name}: {action.option_strings} missing from the README synopsis"
                )


def test_trees_over_a_custom_schema_open_with_dash_s(tmp_path):
    """show, export and eval take -s FILE for a tree made over a schema file that is not shipped."""
    from support import REPO

    from xain_verify import TreePolicy

    text = (REPO / "xain_verify" / "model" / "schemas" / "crowdnav.toml").read_text()
    schema = tmp_path / "copy.toml"
    schema.write_text(text.replace('name = "crowdnav"', 'name = "crowdnav-copy"', 1))
    tree = TreePolicy.load(EXAMPLE)
    custom = tree.replace(schema=str(schema), provenance={})
    path = tmp_path / "t.json"
    custom.save(path)
    code, _, err = run_cli("show", path)
    assert code == 2 and "unknown schema 'crowdnav-copy'" in err
    code, out, err = run_cli("show", path, "-s", schema)
    assert code == 0 and "crowdnav-copy" in out, err
    code, out, err = run_cli("export", path, "--schema", schema)
    assert code == 0 and "action: stop" in out, err
    code, out, err = run_cli("eval", path, "-s", schema, "--scenario", "stage1", "--episodes", "1")
    assert code == 0 and "t.json" in out, err
    # A schema the simulator cannot feed is refused before any episode.
    other = tmp_path / "other.toml"
    other.write_text(schema.read_text().replace('name = "stop"', 'name = "halt"'))
    other_tree = tree.replace(schema=str(other), provenance={})
    other_tree.save(tmp_path / "o.json")
    code, _, err = run_cli("eval", tmp_path / "o.json", "-s", other, "--scenario", "stage1")
    assert code == 2 and "speaks 'crowdnav'" in err and len(err.strip().splitlines()) == 1
