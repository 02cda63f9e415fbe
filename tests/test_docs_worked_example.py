"""docs/adding-a-spec.md, run step by step: the worked example cannot rot.

Every ```` ```toml file=NAME ```` block is written to NAME, every ``$ command``
line of a ```` ```console ```` block is run by bash, in order, in a scratch
folder with the repository's ``trees/`` beside it, and its exit status must be
the ``# exit N`` written after it (0 when none is written).
"""

import os
import re
import subprocess
import sys

import pytest
from support import REPO

DOC = REPO / "docs/adding-a-spec.md"
FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```\s*$", re.S | re.M)


def steps(text: str):
    """(kind, payload) in document order: ("file", (name, body)) or ("run", (cmd, code))."""
    for lang, info, body in FENCE.findall(text):
        if lang == "toml" and (m := re.search(r"file=(\S+)", info)):
            yield "file", (m.group(1), body)
        elif lang == "console":
            for line in body.splitlines():
                if line.startswith("$ "):
                    m = re.search(r"#\s*exit\s+(\d+)\s*$", line)
                    yield "run", (line[2:], int(m.group(1)) if m else 0)


def test_the_document_has_the_steps_the_issue_names():
    kinds = [(k, p[0].split()[:2] if k == "run" else p[0]) for k, p in steps(DOC.read_text())]
    commands = [" ".join(p) for k, p in kinds if k == "run"]
    assert kinds[0] == ("file", "turn-into-obstacle.toml")
    for needed in ("xain-verify check", "xain-verify fix", "xain-verify verify-certificate"):
        assert needed in commands, needed


@pytest.mark.skipif(sys.platform == "win32", reason="bash")
def test_every_command_of_the_worked_example(tmp_path):
    shim = tmp_path / "bin"
    shim.mkdir()
    # `xain-verify` is this checkout's code, whatever is installed.
    (shim / "xain-verify").write_text(
        f'#!/bin/sh\nexec "{sys.executable}" -P -m xain_verify "$@"\n'
    )
    (shim / "xain-verify").chmod(0o755)
    env = {**os.environ, "PATH": f"{shim}:{os.environ['PATH']}", "PYTHONPATH": str(REPO)}
    work = tmp_path / "work"
    work.mkdir()
    (work / "trees").symlink_to(REPO / "trees")
    ran = 0
    for kind, payload in steps(DOC.read_text()):
        if kind == "file":
            name, body = payload
            (work / name).write_text(body)
            continue
        command, expected = payload
        proc = subprocess.run(
            ["bash", "-c", command], cwd=work, env=env, capture_output=True, text=True, timeout=300
        )
        assert proc.returncode == expected, (command, proc.stdout[-2000:], proc.stderr[-2000:])
        assert "Traceback" not in proc.stderr, (command, proc.stderr)
        ran += 1
    assert ran >= 6
