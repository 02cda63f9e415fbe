"""`xain-verify simtest`: exit codes, the written world, the eval round-trip, the README snippet."""

import json
import re
import subprocess
import sys

import pytest
from support import REPO, run_cli

from xain_verify.cli._simtest import _PROPERTY_NAMES
from xain_verify.simtest import PROPERTIES

TREE = REPO / "trees/crowdnav/mviper.json"


def test_the_cli_lists_every_property():
    assert _PROPERTY_NAMES == tuple(PROPERTIES)


def test_a_failure_is_shrunk_written_and_reproduced_by_eval(tmp_path):
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(
        "simtest", TREE, "--scenario", "utrap", "--property", "no-oscillation",
        "--examples", "6", "--out", out, "--no-progress", cwd=REPO,
    )  # fmt: skip
    assert code == 1, stderr
    assert "FAIL no-oscillation: oscillates at step" in stdout
    report = json.loads((out / "report.json").read_text())
    assert report["property"] == "no-oscillation" and report["shrunk"]["obstacles"] <= 3
    assert (out / "no-oscillation.png").stat().st_size > 1000
    assert any((out / "hypothesis").rglob("*"))
    world = out / "no-oscillation.toml"
    code, stdout, stderr = run_cli(
        "eval", TREE, "--scenario", world, "--episodes", "1", "--json", tmp_path / "e.json"
    )
    assert code == 0, stderr
    episode = json.loads((tmp_path / "e.json").read_text())["results"][0]["episodes"][0]
    assert episode["oscillation"] and episode["event"] == report["event"]
    assert episode["steps"] == report["steps"]


def test_nothing_failing_exits_0(tmp_path):
    code, stdout, stderr = run_cli(
        "simtest", TREE, "--scenario", "utrap", "--property", "no-collision",
        "--examples", "3", "--out", tmp_path, "--no-progress", cwd=REPO,
    )  # fmt: skip
    assert code == 0, stderr
    assert "PASS" in stdout and not list(tmp_path.glob("*.toml"))


@pytest.mark.parametrize(
    "args, message",
    [
        (["nowhere.json"], "no such policy file"),
        ([TREE, "--examples", "0"], "--examples: must be at least 1"),
        ([TREE, "--examples", "100001"], "--examples: must be at most 100,000"),
        ([TREE, "--jobs", "0"], "--jobs: must be at least 1"),
        ([TREE, "--jobs", "65"], "--jobs: must be at most 64"),
        ([TREE, "--seed", "-1"], "--seed: must be at least 0"),
        ([TREE, "--scenario", "nowhere"], "unknown scenario"),
        ([TREE, "--property", "fast"], "invalid choice"),
        ([TREE, "--out", TREE], "--out exists and is not a folder"),
    ],
)
def test_bad_input_exits_2(args, message):
    code, _stdout, stderr = run_cli("simtest", *args, cwd=REPO)
    assert code == 2 and message in stderr and "Traceback" not in stderr


def test_the_readme_snippet_runs(tmp_path):
    readme = (REPO / "README.md").read_text()
    snippet = re.search(r"```python\n(# test_my_policy.py\n.*?)```", readme, re.S).group(1)
    (tmp_path / "test_my_policy.py").write_text(snippet)
    proc = subprocess.run(
        # A fixed hypothesis seed: the same worlds on every run, so the promise is testable.
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", tmp_path,
         "--hypothesis-seed=0", tmp_path / "test_my_policy.py"],
        cwd=REPO, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed" in proc.stdout
