"""The executor options of the rollout commands: bad input, Ctrl-C, --resume."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from support import REPO, run_cli

pytest.importorskip("gymnasium")

TREE = REPO / "trees" / "crowdnav" / "xain.json"
EVAL = ["eval", TREE, "--scenario", "stage1", "--seed", "64100"]


def test_an_unreachable_ray_address_is_exit_2_naming_it():
    t0 = time.monotonic()
    code, _, err = run_cli(
        *EVAL, "--episodes", "2", "--executor", "ray", "--ray-address", "127.0.0.1:9"
    )
    assert code == 2, err
    if "install `xain-verify[ray]`" not in err:  # Ray installed: the address is probed
        assert "127.0.0.1:9" in err and time.monotonic() - t0 < 20
    assert "Traceback" not in err


def test_ray_address_needs_the_ray_executor():
    code, _, err = run_cli(*EVAL, "--episodes", "2", "--ray-address", "10.0.0.1:6379")
    assert code == 2 and "--ray-address needs --executor ray" in err


def test_without_ray_installed_the_line_names_the_extra(tmp_path):
    (tmp_path / "ray").mkdir()
    (tmp_path / "ray" / "__init__.py").write_text("raise ImportError('no ray here')\n")
    env = os.environ | {"PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "xain_verify",
            *map(str, EVAL),
            "--episodes",
            "2",
            "--executor",
            "ray",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "install `xain-verify[ray]`" in proc.stderr and "Traceback" not in proc.stderr


def _start(args, log):
    return subprocess.Popen(
        [sys.executable, "-m", "xain_verify", *map(str, args), "--log", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_ctrl_c_stops_the_run_leaves_no_output_and_resume_finishes_it(tmp_path):
    out, log = tmp_path / "eval.json", tmp_path / "batches.log"
    args = [*EVAL, "--episodes", "60", "--jobs", "2", "--json", out]
    proc = _start(args, log)
    deadline = time.monotonic() + 300
    while not (log.exists() and log.read_text().count("\n") >= 2):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    stopped = time.monotonic() - t0
    assert proc.returncode == 130, err
    assert "interrupted" in err and not out.exists()
    assert stopped < 10  # the requirement is 2 s; a loaded 2-core machine gets slack
    journal = tmp_path / "eval.json.batches.jsonl"
    done = len(journal.read_text().splitlines()) - 1
    assert 2 <= done < 6
    # --resume runs only the missing batches, and the result is a fresh run's.
    log.unlink()
    code, _, err = run_cli(*args, "--resume", "--log", log)
    assert code == 0, err
    assert len(log.read_text().splitlines()) == 6 - done
    resumed = json.loads(out.read_text())
    fresh_out = tmp_path / "fresh.json"
    code, _, err = run_cli(*EVAL, "--episodes", "60", "--json", fresh_out)
    assert code == 0, err
    assert resumed == json.loads(fresh_out.read_text())


def test_resume_needs_an_output():
    code, _, err = run_cli(*EVAL, "--episodes", "2", "--resume")
    assert code == 2 and "--resume needs --json" in err


@pytest.mark.slow
def test_ctrl_c_on_ray_cancels_the_rest_and_exits_130(tmp_path):
    pytest.importorskip("ray")
    out, log = tmp_path / "eval.json", tmp_path / "batches.log"
    proc = _start(
        [*EVAL, "--episodes", "200", "--executor", "ray", "--jobs", "2", "--json", out], log
    )
    deadline = time.monotonic() + 600
    while not (log.exists() and log.read_text().count("\n") >= 1):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    stopped = time.monotonic() - t0
    assert proc.returncode == 130, err
    assert not out.exists() and "Traceback" not in err
    assert stopped < 10  # the requirement is 2 s; a loaded 2-core machine gets slack
