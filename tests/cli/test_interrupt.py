"""Ctrl-C and failures leave nothing (issue 23.6).

Each long command is started as a real process, given time to start working (its
first output appears), then sent SIGINT: it exits 130 and leaves no file and no
folder it created, and a file it would have replaced is as it was.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from support import REPO, run_cli

HANDBUILT = REPO / "trees/examples/handbuilt.json"
XAIN = REPO / "trees/crowdnav/xain.json"
EXPERT = REPO / "trees/crowdnav/expert.zip"


def _files(folder):
    return sorted(
        (p.relative_to(folder).as_posix(), p.read_bytes() if p.is_file() else None)
        for p in folder.rglob("*")
    )


def _interrupt(args, tmp_path, started, *, timeout=240):
    """Run ``xain-verify ARGS`` in ``tmp_path``, wait until ``started()`` holds, SIGINT it."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "xain_verify", *map(str, args)],
        cwd=REPO,  # the shipped defaults (trees/crowdnav/...) are relative to it
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.monotonic() + timeout
    try:
        while not started():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the command never started working"
            time.sleep(0.05)
        time.sleep(0.3)  # well inside the work
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, out, err


def _setup(tmp_path):
    (tmp_path / "o").mkdir()
    keep = tmp_path / "o" / "keep.txt"
    keep.write_text("a file the command must not touch\n")
    return _files(tmp_path)


def _case(command: str, t):
    """The command line of ``command`` writing into ``t``, and the file that shows it is working."""
    if command == "fix":  # fix writes the tree, then evaluates it: interrupted in the evaluation
        args = ["fix", HANDBUILT, "-o", t / "o/f.json", "--certificate", t / "o/c.json"]
        args += ["--report", t / "o/r.json", "--eval", "stage3", "--episodes", "200"]
        return args, t / "o/f.json"
    if command == "eval":
        args = ["eval", HANDBUILT, "--scenario", "stage3", "--episodes", "500"]
        args += ["--backend", "fast", "--plot", t / "plots/run", "--json", t / "o/e.json"]
        return args, t / "plots/run"
    if command == "table":
        args = ["table", "--xain", HANDBUILT, "--episodes", "50", "--backend", "fast"]
        return [*args, "-o", t / "tables/t1"], t / "tables/t1"
    if command == "simtest":
        args = ["simtest", HANDBUILT, "--examples", "2000", "--backend", "fast"]
        return [*args, "--out", t / "found/s", "--no-progress"], t / "found/s"
    args = ["extract", EXPERT, "--quick", "--no-progress", "--log", t / "o/x.log"]
    return [*args, "-o", t / "o/x.json"], t / "o/x.log"


COMMANDS = ["eval", "extract", "fix", "simtest", "table"]


@pytest.mark.parametrize("command", COMMANDS)
def test_sigint_exits_130_and_leaves_nothing(command, tmp_path):
    if command == "extract":
        pytest.importorskip("torch")
    before = _setup(tmp_path)
    args, marker = _case(command, tmp_path)
    code, out, err = _interrupt(args, tmp_path, marker.exists)
    assert code == 130, out + err
    assert "interrupted" in err and "Traceback" not in err
    # A run's batch journal is kept, as training checkpoints are: `--resume` reads it.
    after = [(p, c) for p, c in _files(tmp_path) if not str(p).endswith("batches.jsonl")]
    assert after == before


def test_table_with_bad_input_leaves_no_folder(tmp_path):
    code, _, err = run_cli("table", "--xain", REPO / "README.md", "-o", tmp_path / "tt/x")
    assert code == 2 and "README.md" in err
    assert list(tmp_path.iterdir()) == []


def test_the_transaction_restores_what_it_replaced(tmp_path):
    from xain_verify._io import atomic_write_text, check_output_dir, output_transaction

    kept = tmp_path / "kept.json"
    kept.write_text(json.dumps({"old": True}))
    with pytest.raises(KeyboardInterrupt), output_transaction():
        atomic_write_text(kept, "new")
        folder = check_output_dir(tmp_path / "a/b/c", option="-o", create=True)
        atomic_write_text(folder / "x.txt", "x")
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.json"]
    assert json.loads(kept.read_text()) == {"old": True}
    with output_transaction() as tx:
        atomic_write_text(kept, "new")
        tx.commit()
    assert kept.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["kept.json"]
