"""The C header: compiled by the system compiler, it routes like the tree on every test state."""

import re
import subprocess

import numpy as np
import pytest
from support import cli, needs_cc, random_tree, run_cli, shipped_trees, two_action_schema

from xain_verify import TreePolicy, load_schema
from xain_verify.deploy import equivalence_states, export_c, verify_export
from xain_verify.deploy._compile import compile_header
from xain_verify.deploy._routing import hex32

pytestmark = needs_cc


def _verify(tmp_path, tree, text, **kw):
    path = tmp_path / "policy.h"
    path.write_text(text)
    return verify_export(path, tree, **kw)


@pytest.mark.parametrize("path", shipped_trees(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_trees_route_like_the_tree(tmp_path, path):
    tree = TreePolicy.load(path)
    result = _verify(tmp_path, tree, export_c(tree))
    assert result.verified, result.changes
    assert result.states["random"] == 100_000
    assert result.states["threshold neighbours"] == 2 * (tree.node_count - tree.n_leaves)
    assert result.states["leaf interiors"] > 0.9 * tree.n_leaves


@pytest.mark.parametrize("path", ["trees/crowdnav/xain.json", "trees/warehouse/xain_all.json"])
def test_walk_style_routes_like_the_tree(tmp_path, path):
    tree = TreePolicy.load(path)
    result = _verify(tmp_path, tree, export_c(tree, style="walk"))
    assert result.verified, result.changes
    assert result.style == "walk"


@pytest.mark.parametrize(
    ("n_internal", "style"), [(0, "nested"), (0, "walk"), (1, "walk"), (300, "nested"),
                              (300, "walk"), (10_000, "nested"), (10_000, "walk")],
)  # fmt: skip
def test_random_trees_up_to_20k_nodes(tmp_path, crowdnav, n_internal, style):
    tree = random_tree(crowdnav, n_internal, seed=n_internal + 1)
    assert tree.node_count == 2 * n_internal + 1
    result = _verify(tmp_path, tree, export_c(tree, style=style), n_random=20_000)
    assert result.verified, result.changes


def test_thresholds_that_round_badly(tmp_path, crowdnav):
    # Thresholds between float32 values, on them, at -0.0, subnormal, beyond FLT_MAX and
    # below -FLT_MAX (a -INFINITY literal): the states at both float32 neighbours decide.
    tree = random_tree(crowdnav, 2000, seed=5)
    t = tree.threshold[~tree.is_leaf]
    assert (t != tree.threshold32[~tree.is_leaf]).any() and (t < -3.5e38).any()
    text = export_c(tree)
    assert "-INFINITY" in text and "#include <math.h>" in text
    assert _verify(tmp_path, tree, text, n_random=1000).verified


def test_a_double_literal_or_nearest_rounding_would_fail(tmp_path, crowdnav):
    """The test states are strong enough to catch the rounding the issue warns about."""
    tree = random_tree(crowdnav, 500, seed=11)
    states = equivalence_states(tree, n_random=1000)
    X = np.concatenate(list(states.values()))
    text = export_c(tree)
    # The same header with each threshold rounded to the nearest float32 (what a cast does).
    nearest = np.float32(tree.threshold)
    wrong = text
    for n in np.flatnonzero(~tree.is_leaf & (nearest != tree.threshold32)):
        wrong = wrong.replace(
            f"<= {hex32(tree.threshold32[n])}f) {{ /* node {n}:",
            f"<= {hex32(nearest[n])}f) {{ /* node {n}:",
        )
    assert wrong != text
    run = compile_header(wrong, n_features=crowdnav.n_features).run
    assert (run(X) != tree.predict(X)).any()
    # ... and so is `<` for `<=`.
    run = compile_header(text.replace("] <= ", "] < "), n_features=crowdnav.n_features).run
    assert (run(X) != tree.predict(X)).any()


@pytest.mark.parametrize("cc", ["gcc", "clang", "g++", "clang++"])
def test_clean_under_warnings_with_each_compiler(tmp_path, cc):
    import shutil

    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed")
    tree = TreePolicy.load("trees/crowdnav/xain.json")
    lang = ["-x", "c++", "-std=c++17"] if cc.endswith("++") else ["-std=c99"]
    for style in ("nested", "walk"):
        (tmp_path / "policy.h").write_text(export_c(tree, style=style))
        (tmp_path / "main.c").write_text(
            '#include <stdio.h>\n#include "policy.h"\n'
            "int main(void) { float obs[XAIN_POLICY_N_FEATURES] = {0}; "
            'printf("%d %s %s %s\\n", xain_policy(obs), XAIN_POLICY_TREE_HASH, '
            "XAIN_POLICY_SCHEMA_HASH, XAIN_POLICY_SCHEMA_NAME); return 0; }\n"
        )
        exe = tmp_path / "main"
        subprocess.run(
            [cc, *lang, "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1", "-o", str(exe),
             str(tmp_path / "main.c")], check=True, capture_output=True, text=True,
        )  # fmt: skip
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
        assert out == [str(tree.predict(np.zeros((1, 213)))[0]), tree.content_hash,
                       tree.schema.hash, "crowdnav"]  # fmt: skip


def test_header_records_hashes_and_has_no_heap_or_recursion(tmp_path):
    tree = TreePolicy.load("trees/examples/handbuilt_repaired.json")
    cert = tmp_path / "cert.json"
    assert run_cli("check", "trees/examples/handbuilt_repaired.json", "--certificate", cert)[0] == 0
    from xain_verify._io import file_sha256

    text = export_c(tree, certificate=cert)
    for value in (tree.content_hash, tree.schema.hash, file_sha256(cert)):
        assert text.count(value) == 2  # in the header comment and as a constant
    assert f'#define XAIN_POLICY_CERTIFICATE_HASH "{file_sha256(cert)}"' in text
    assert "#include" not in text and "malloc" not in text
    body = text.split("static inline int xain_policy(")[1]
    assert "xain_policy(" not in body  # never calls itself: no recursion
    # Every threshold literal is exact: it reads back to the float32 the tree compares against.
    literals = re.findall(r"<= (\S+)f\)", text)
    assert sorted(float.fromhex(v) for v in literals) == sorted(
        float(v) for v in tree.threshold32[~tree.is_leaf]
    )


def test_names_from_the_schema_cannot_end_a_comment(tmp_path):
    tree = random_tree(two_action_schema(), 50, seed=3)
    text = export_c(tree)
    assert "*/ ??/" not in text and "go */" not in text
    assert _verify(tmp_path, tree, text, n_random=5000).verified


def test_tamper_one_ulp_names_the_node(tmp_path):
    """Must show: a threshold moved by 1 ulp fails verify-export, naming the node."""
    path = "trees/crowdnav/xain.json"
    tree = TreePolicy.load(path)
    text = export_c(tree)
    node = int(np.flatnonzero(~tree.is_leaf)[137])
    old = hex32(tree.threshold32[node])
    new = hex32(np.nextafter(tree.threshold32[node], np.float32(np.inf)))
    marker = f"<= {old}f) {{ /* node {node}:"
    assert text.count(marker) == 1
    header = tmp_path / "tampered.h"
    header.write_text(text.replace(marker, f"<= {new}f) {{ /* node {node}:"))
    result = verify_export(header, tree, n_random=1000)
    assert not result.verified
    assert result.changes[0] == (
        f"node {node}: threshold {new} in the artifact, the tree compares at {old} (1 ulp above)"
    )
    code, out, err = run_cli("verify-export", header, path, "--random", "1000")
    assert code == 1 and err == ""
    assert f"differs: node {node}: threshold {new}" in out and "NOT verified" in out
    # The same edit in the walk style's table.
    walk = export_c(tree, style="walk")
    start = walk.index("threshold[")
    lits = list(re.finditer(r"-?0x[0-9a-f.]+p[+-]\d+f", walk[start:]))
    header.write_text(
        walk[: start + lits[node].start()] + new + "f" + walk[start + lits[node].end() :]
    )
    code, out, _ = run_cli("verify-export", header, path, "--random", "1000")
    assert code == 1 and f"differs: node {node}: threshold {new}" in out


def test_edits_outside_the_numbers_are_refused(tmp_path, capsys):
    path = "trees/examples/handbuilt.json"
    tree = TreePolicy.load(path)
    text = export_c(tree)
    header = tmp_path / "edited.h"
    for edited in (
        text.replace("] <= ", "] < ", 1),  # the comparison
        text.replace("#endif", '#include "/etc/passwd"\n#endif'),  # anything added
        text.replace("    ", "\t"),  # reformatted
        text[: len(text) // 2],  # truncated
    ):
        header.write_text(edited)
        code, out, err = cli(capsys, "verify-export", header, path)
        assert code == 2 and out == "" and len(err.splitlines()) == 1, (code, out, err)
        assert str(header) in err and "export" in err


def test_hash_and_certificate_mismatches(tmp_path, capsys):
    repaired = "trees/examples/handbuilt_repaired.json"
    other = "trees/examples/handbuilt.json"
    cert = tmp_path / "cert.json"
    assert cli(capsys, "check", repaired, "--certificate", cert)[0] == 0
    header = tmp_path / "policy.h"
    assert cli(capsys, "export", repaired, "--to", "c", "-o", header, "--certificate", cert)[0] == 0
    code, out, _ = cli(capsys, "verify-export", header, repaired, "--certificate", cert)
    assert code == 0 and "verified:" in out and "100,000 random" in out
    # Another tree over the same schema: hash and nodes differ.
    code, out, _ = cli(capsys, "verify-export", header, other)
    assert code == 1 and "differs: tree hash" in out
    # The right tree, a certificate of another tree: bad input.
    # (the same nodes with another provenance: another content hash, certified)
    twin = tmp_path / "twin.json"
    t = TreePolicy.load(repaired)
    TreePolicy(schema=t.schema, left=t.left, right=t.right, feature=t.feature,
               threshold=t.threshold, action=t.action, provenance={"twin": True}).save(twin)  # fmt: skip
    cert2 = tmp_path / "cert2.json"
    assert cli(capsys, "check", twin, "--certificate", cert2)[0] == 0
    code, out, err = cli(capsys, "verify-export", header, repaired, "--certificate", cert2)
    assert code == 2 and out == "" and "not for this tree" in err
    code, out, _ = cli(capsys, "verify-export", header, twin, "--random", "1000")
    assert code == 1 and "differs: tree hash" in out and "node" not in out.split("differs:")[1]
    # A header bound to no certificate, checked against one.
    plain = tmp_path / "plain.h"
    assert cli(capsys, "export", repaired, "--to", "c", "-o", plain)[0] == 0
    code, out, _ = cli(capsys, "verify-export", plain, repaired, "--certificate", cert)
    assert code == 1 and "bound to no certificate" in out
    # Bound to one, not given: verified, with a warning.
    code, out, _ = cli(capsys, "verify-export", header, repaired)
    assert code == 0 and "warning: the artifact is bound to certificate" in out


def test_export_bad_input(tmp_path, capsys):
    tree = tmp_path / "tree.json"
    tree.write_bytes(open("trees/examples/handbuilt_repaired.json", "rb").read())
    before = tree.read_bytes()
    cert = tmp_path / "cert.json"
    assert cli(capsys, "check", tree, "--certificate", cert)[0] == 0
    cert_bytes = cert.read_bytes()
    for args in (
        ["--to", "c", "-o", tree],  # over the input tree
        ["--to", "c", "-o", cert, "--certificate", cert],  # over the certificate
        ["--to", "onnx"],  # a binary model needs -o
        ["--to", "text", "--certificate", cert],  # --certificate is for c/onnx
        ["--to", "onnx", "-o", tmp_path / "m.onnx", "--c-style", "walk"],
    ):
        code, out, err = cli(capsys, "export", tree, *args)
        assert code == 2 and out == "" and len(err.splitlines()) == 1, (args, err)
    assert tree.read_bytes() == before and cert.read_bytes() == cert_bytes
    # A certificate of another tree: exit 2, nothing written.
    other = tmp_path / "other.json"
    assert cli(capsys, "check", "trees/examples/handbuilt_repaired.json", "--only-spec", "freezing",
                   "--certificate", other)[0] == 0  # fmt: skip
    out_h = tmp_path / "x.h"
    code, _, err = cli(capsys, "export", "trees/crowdnav/mviper.json", "--to", "c", "-o", out_h,
                           "--certificate", other)  # fmt: skip
    assert code == 2 and "not for this tree" in err and not out_h.exists()


def test_not_an_export(tmp_path, capsys):
    for name, data in (
        ("tree.json", open("trees/examples/handbuilt.json", "rb").read()),
        ("empty.h", b""),
        ("random.onnx", bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8))),
        ("other.h", b"#pragma once\nint xain_policy(const float *obs) { return 0; }\n"),
    ):
        path = tmp_path / name
        path.write_bytes(data)
        code, out, err = cli(capsys, "verify-export", path, "trees/examples/handbuilt.json")
        assert code == 2 and out == "" and "not an xain-verify export" in err, (name, err)
    code, _, err = cli(capsys, "verify-export", tmp_path, "trees/examples/handbuilt.json")
    assert code == 2 and "not a regular file" in err


def test_header_for_another_schema(tmp_path, capsys):
    header = tmp_path / "two.h"
    header.write_text(export_c(random_tree(two_action_schema(), 5, seed=1)))
    code, _, err = cli(capsys, "verify-export", header, "trees/examples/handbuilt.json")
    assert code == 2 and "features" in err


def test_stdout_and_cli_roundtrip(tmp_path, capsys):
    code, out, _ = cli(capsys, "export", "trees/examples/handbuilt.json", "--to", "c")
    assert code == 0 and out == export_c(TreePolicy.load("trees/examples/handbuilt.json"))
    assert load_schema("crowdnav").n_features == 213


def test_missing_compiler_or_extra(tmp_path, monkeypatch, capsys):
    from xain_verify.cli import main

    header = tmp_path / "policy.h"
    header.write_text(export_c(TreePolicy.load("trees/examples/handbuilt.json")))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert main(["verify-export", str(header), "trees/examples/handbuilt.json"]) == 2
    err = capsys.readouterr().err
    assert "no-such-cc" in err and "is not found" in err and len(err.splitlines()) == 1
    monkeypatch.setitem(__import__("sys").modules, "onnx", None)
    out = tmp_path / "m.onnx"
    assert main(["export", "trees/examples/handbuilt.json", "--to", "onnx", "-o", str(out)]) == 2
    assert "install `xain-verify[deploy]`" in capsys.readouterr().err and not out.exists()


def test_large_tables_and_the_deepest_tree(tmp_path, crowdnav):
    # Over 32,767 nodes the walk's child table needs `long`; a chain as deep as a tree may
    # be (MAX_DEPTH) nests 128 blocks, within what gcc and clang accept.
    from xain_verify.model._tree import MAX_DEPTH

    wide = random_tree(crowdnav, 17_000, seed=9)
    assert "static const long child" in export_c(wide, style="walk")
    assert _verify(tmp_path, wide, export_c(wide, style="walk"), n_random=1000).verified
    n = 2 * MAX_DEPTH + 1
    inner = [i % 2 == 0 and i < n - 1 for i in range(n)]  # 0, 2, ...: a leaf to the left
    left = [i + 1 if inner[i] else -1 for i in range(n)]
    right = [i + 2 if inner[i] else -1 for i in range(n)]
    chain = TreePolicy(
        schema=crowdnav, left=left, right=right,
        feature=[0 if x >= 0 else -1 for x in left],
        threshold=[20.0 - i / 16 if left[i] >= 0 else 0.0 for i in range(n)],
        action=[-1 if x >= 0 else i % 10 for i, x in enumerate(left)],
    )  # fmt: skip
    assert chain.max_depth == MAX_DEPTH
    assert _verify(tmp_path, chain, export_c(chain), n_random=1000).verified


def test_cflags_of_the_robot_build(tmp_path, crowdnav, monkeypatch):
    monkeypatch.setenv("CFLAGS", "-O3 -ffast-math")
    tree = random_tree(crowdnav, 2000, seed=21)
    result = _verify(tmp_path, tree, export_c(tree), n_random=5000)
    assert result.verified, result.changes
    assert result.runner.endswith("-O2 -O3 -ffast-math")
