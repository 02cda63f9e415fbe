"""Release gating from other projects: the JUnit report CI systems read, the pre-commit hook."""

from pathlib import Path

import pytest
from support import REPO, run_cli

junitparser = pytest.importorskip("junitparser")
yaml = pytest.importorskip("yaml")  # pre-commit's own dependency

BROKEN = REPO / "trees/examples/handbuilt.json"
FIXED = REPO / "trees/examples/handbuilt_repaired.json"


def _junit(tmp_path: Path, *args) -> tuple[int, junitparser.JUnitXml]:
    out = tmp_path / "report.xml"
    code, _, err = run_cli("check", *args, "--format", "junit", "-o", out)
    assert code in (0, 1), err
    return code, junitparser.JUnitXml.fromfile(str(out))


def test_junit_is_read_by_a_junit_parser_one_case_per_tree_and_spec(tmp_path):
    code, xml = _junit(tmp_path, BROKEN, FIXED)
    assert code == 1
    suites = list(xml)
    assert [s.name for s in suites] == [str(BROKEN), str(FIXED)]
    for suite in suites:
        cases = {c.name: c for c in suite}
        assert set(cases) == {"freezing", "blocking", "collision", "goal-ahead-idle"}
        assert suite.tests == 4
    broken = {c.name: c for c in suites[0]}
    (failure,) = broken["freezing"].result
    assert isinstance(failure, junitparser.Failure)
    assert "leaf 18" in failure.text and "witness" in failure.text  # the witness travels
    assert all(c.is_passed for c in suites[1])
    assert xml.failures == 1 and xml.errors == 0


def test_pre_commit_hook_manifest_runs_the_console_script():
    hooks = yaml.safe_load((REPO / ".pre-commit-hooks.yaml").read_text())
    (hook,) = hooks
    assert hook["id"] == "xain-verify-check"
    assert hook["language"] == "python" and hook["pass_filenames"] is True
    assert hook["entry"].split()[:2] == ["xain-verify", "check"]
    # The console script the hook names is the one pyproject.toml installs.
    assert 'xain-verify = "xain_verify.cli:main"' in (REPO / "pyproject.toml").read_text()


def test_the_hook_picks_trees_itself_and_is_never_silent():
    (hook,) = yaml.safe_load((REPO / ".pre-commit-hooks.yaml").read_text())
    # No `files:` pattern to get wrong: every changed file goes to `check --select`, which
    # keeps the trees (by content or configured glob) and names the others.
    assert "files" not in hook and hook["types"] == ["file"]
    assert "--select" in hook["entry"].split() and hook["verbose"] is True
