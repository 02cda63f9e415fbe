"""docs/deploy.md: its commands run, its C loop and ROS 2 sketch compile, the loop drives right."""

import re
import shlex
import shutil
import subprocess

import numpy as np
import pytest
from support import REPO, needs_cc, run_cli

from xain_verify import TreePolicy
from xain_verify.deploy import equivalence_states, export_c

DOC = (REPO / "docs/deploy.md").read_text()
TREE = "trees/crowdnav/xain.json"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", DOC, re.DOTALL)


def _listing(name: str) -> str:
    found = [
        b
        for b in _blocks("c") + _blocks("cpp")
        if b.split("\n", 1)[0].endswith(f"file: {name} */") or b.startswith(f"// file: {name}")
    ]
    assert len(found) == 1, name
    return found[0]


def test_commands_run_in_order(tmp_path):
    (tmp_path / "trees/crowdnav").mkdir(parents=True)
    shutil.copy(REPO / TREE, tmp_path / TREE)
    commands = [line.split("#")[0].strip() for line in _blocks("sh")[0].splitlines()]
    assert len(commands) == 4
    for command in commands:
        argv = shlex.split(command)
        assert argv[0] == "xain-verify"
        if argv[1] == "verify-export" and shutil.which("cc") is None:
            continue
        code, out, err = run_cli(*argv[1:], cwd=tmp_path)
        assert code == 0, (command, out, err)


@needs_cc
def test_c_control_loop_drives_like_the_tree(tmp_path):
    tree = TreePolicy.load(TREE)
    (tmp_path / "xain_policy.h").write_text(export_c(tree))
    (tmp_path / "control_loop.c").write_text(_listing("control_loop.c"))
    X = np.concatenate(list(equivalence_states(tree, n_random=200).values()))[::7]
    rows = ",\n".join("{" + ", ".join(f"{float(v).hex()}f" for v in x) + "}" for x in X)
    (tmp_path / "robot.c").write_text(
        '#include <stdio.h>\n#include <string.h>\n#include "xain_policy.h"\n'
        f"static const float STATES[{len(X)}][XAIN_POLICY_N_FEATURES] = {{{rows}}};\n"
        "static int k = 0;\n"
        "int robot_read_observation(float obs[XAIN_POLICY_N_FEATURES]);\n"
        "void robot_send_velocity(float v, float w);\n"
        "int robot_read_observation(float obs[XAIN_POLICY_N_FEATURES])\n"
        f"{{ if (k == {len(X)}) return 0; memcpy(obs, STATES[k++], sizeof STATES[0]); return 1; }}\n"
        'void robot_send_velocity(float v, float w) { printf("%a %a\\n", v, w); }\n'
    )
    exe = tmp_path / "loop"
    subprocess.run(
        ["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-o", exe,
         tmp_path / "control_loop.c", tmp_path / "robot.c"], check=True, capture_output=True,
    )  # fmt: skip
    out = subprocess.run([exe], check=True, capture_output=True, text=True).stdout.splitlines()
    assert out[0] == f"policy {tree.content_hash} (schema crowdnav), certificate "
    got = np.array([[float.fromhex(s) for s in line.split()] for line in out[1:]])
    actions = tree.schema.actions
    want = np.array([[actions[a].v, actions[a].w] for a in tree.predict(X)])
    assert got.shape == (len(X), 2) and (got == want).all()


@pytest.mark.skipif(shutil.which("c++") is None, reason="no C++ compiler (c++)")
def test_ros2_sketch_compiles_against_the_stub(tmp_path):
    tree = TreePolicy.load(TREE)
    (tmp_path / "xain_policy.h").write_text(export_c(tree))
    (tmp_path / "xain_policy_node.cpp").write_text(_listing("xain_policy_node.cpp"))
    subprocess.run(
        ["c++", "-std=c++17", "-Wall", "-Wextra", "-Werror", "-I", REPO / "tests/deploy/ros2_stub",
         "-I", tmp_path, "-o", tmp_path / "node", tmp_path / "xain_policy_node.cpp"],
        check=True, capture_output=True,
    )  # fmt: skip


def test_onnx_snippet_runs(tmp_path, monkeypatch):
    pytest.importorskip("onnxruntime", reason="onnxruntime is not installed (xain-verify[deploy])")
    assert (
        run_cli("export", REPO / TREE, "--to", "onnx", "-o", tmp_path / "xain_policy.onnx")[0] == 0
    )
    monkeypatch.chdir(tmp_path)
    (snippet,) = _blocks("python")
    exec(compile(snippet, "docs/deploy.md", "exec"), {})
