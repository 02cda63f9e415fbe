"""The CI recipe of docs/ci.md: the GitHub Actions workflow and the GitLab job are valid, have
the permissions and reports they need, name a release that exists, and their commands gate a
fresh clone of a scratch repository (trees in policies/, one custom spec)."""

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import venv

import pytest
from support import REPO

yaml = pytest.importorskip("yaml")

GITHUB = REPO / "docs/ci/github-actions.yml"
GITLAB = REPO / "docs/ci/gitlab-ci.yml"
PRE_COMMIT = REPO / "docs/ci/pre-commit-config.yaml"
VERSION = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
TAG = f"v{VERSION}"


@pytest.mark.parametrize(
    ("path", "schema"), [(GITHUB, "vendor.github-workflows"), (GITLAB, "vendor.gitlab-ci")]
)
def test_the_recipes_validate_against_their_schemas(path, schema):
    pytest.importorskip("check_jsonschema")
    proc = subprocess.run(
        [sys.executable, "-m", "check_jsonschema", "--builtin-schema", schema, str(path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.skipif(shutil.which("actionlint") is None, reason="no actionlint on PATH")
def test_actionlint_passes_the_workflow():
    proc = subprocess.run(["actionlint", str(GITHUB)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_workflow_may_upload_sarif_and_uploads_what_check_writes():
    wf = yaml.safe_load(GITHUB.read_text())
    assert wf["permissions"] == {"contents": "read", "security-events": "write"}
    (job,) = wf["jobs"].values()
    steps = job["steps"]
    check = next(s["run"] for s in steps if "xain-verify check" in s.get("run", ""))
    sarif = re.search(r"--format sarif -o (\S+)", check).group(1)
    upload = next(s for s in steps if s.get("uses", "").startswith("github/codeql-action/upload"))
    assert upload["uses"] == "github/codeql-action/upload-sarif@v3"
    assert upload["with"]["sarif_file"] == sarif and "always()" in upload["if"]
    assert any("--require-shipped" in s.get("run", "") for s in steps)


def test_the_gitlab_job_keeps_the_junit_report():
    (job,) = yaml.safe_load(GITLAB.read_text()).values()
    check = next(c for c in job["script"] if "xain-verify check" in c)
    junit = re.search(r"--format junit -o (\S+)", check).group(1)
    assert job["artifacts"]["reports"]["junit"] == junit
    assert job["artifacts"]["when"] == "always"


def test_every_documented_revision_is_the_release_tag_of_this_version():
    revs = {
        "github": yaml.safe_load(GITHUB.read_text())["jobs"]["gate"]["env"]["XAIN_VERIFY_REV"],
        "gitlab": yaml.safe_load(GITLAB.read_text())["xain-verify"]["variables"]["XAIN_VERIFY_REV"],
        "pre-commit": yaml.safe_load(PRE_COMMIT.read_text())["repos"][0]["rev"],
    }
    for doc in ("docs/ci.md", "README.md"):
        for rev in re.findall(r"rev: (v[\w.]+)", (REPO / doc).read_text()):
            revs[f"{doc} {rev}"] = rev
    assert set(revs.values()) == {TAG}, revs
    assert "example.org" not in (REPO / "README.md").read_text()


def _git(cwd, *args):
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True)


def _steps():
    """The workflow's `run:` steps and the GitLab job's script lines, in order."""
    (job,) = yaml.safe_load(GITHUB.read_text())["jobs"].values()
    gh = [(s["name"], s["run"]) for s in job["steps"] if "run" in s]
    gl = [
        (f"gitlab {i}", c)
        for i, c in enumerate(yaml.safe_load(GITLAB.read_text())["xain-verify"]["script"])
    ]
    return gh, gl


@pytest.mark.slow
def test_the_recipe_commands_gate_a_fresh_clone(tmp_path):
    """Run every command of both recipes, as written, in a fresh clone of the scratch
    repository, with xain-verify installed from a clone of this checkout at the release tag."""
    toolkit = tmp_path / "xain-verify"
    _git(tmp_path, "clone", "-q", str(REPO), str(toolkit))
    if _git(toolkit, "tag", "-l", TAG).stdout.strip() != TAG:  # the release step (docs/ci.md)
        _git(toolkit, "-c", "user.email=a@b.c", "-c", "user.name=a", "tag", "-a", TAG, "-m", TAG)
    scratch = tmp_path / "scratch"
    subprocess.run([str(REPO / ".ci/gate_scratch"), str(scratch), f"{sys.executable} -P -m xain_verify"],
                   check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(REPO)})  # fmt: skip
    clone = tmp_path / "clone"
    _git(tmp_path, "clone", "-q", str(scratch), str(clone))
    env_dir = tmp_path / "venv"  # the job's Python: the core's dependencies come from here
    # A current pip, as setup-python and python:3.11 have (the bundled 23.2 rejects file: URLs).
    venv.create(env_dir, system_site_packages=True, with_pip=True, upgrade_deps=True)
    env = {
        **os.environ,
        "PATH": f"{env_dir / 'bin'}:{os.environ['PATH']}",
        "XAIN_VERIFY_URL": f"file://{toolkit}",
        "XAIN_VERIFY_REV": TAG,
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
    }
    env.pop("PYTHONPATH", None)

    def run(command):
        command = command.replace("${{ vars.XAIN_VERIFY_URL }}", env["XAIN_VERIFY_URL"])
        proc = subprocess.run(["bash", "-eo", "pipefail", "-c", command], cwd=clone, env=env,
                              capture_output=True, text=True, timeout=900)  # fmt: skip
        assert "Traceback" not in proc.stderr, proc.stderr
        return proc.returncode, proc.stdout + proc.stderr

    gh, gl = _steps()
    codes = {name: run(cmd) for name, cmd in gh}
    install, check, certs = (codes[n] for n, _ in gh)
    assert install[0] == 0, install[1][-3000:]
    where = subprocess.run(["xain-verify", "--version"], env=env, capture_output=True, text=True)
    assert where.returncode == 0 and str(REPO) not in shutil.which("xain-verify", path=env["PATH"])
    assert check[0] == 1, check[1]  # violates.json and drops-shipped.json fail the check
    sarif = json.loads((clone / "xain-verify.sarif").read_text())
    flagged = {r["locations"][0]["physicalLocation"]["artifactLocation"]["uri"]
               for r in sarif["runs"][0]["results"] if r["level"] == "error"}  # fmt: skip
    assert any("violates.json" in u for u in flagged) and any("drops-shipped" in u for u in flagged)
    assert not any("passes.json" in u for u in flagged)
    assert certs[0] == 1 and "shipped specs NOT checked: blocking, freezing" in certs[1], certs[1]
    gitlab = {name: run(cmd) for name, cmd in gl[1:]}  # the install is the same as above
    assert [c for c, _ in gitlab.values()] == [1, 123], gitlab  # xargs: 123 when one failed
    junit = (clone / "xain-verify.junit.xml").read_text()
    assert junit.count("<testsuite ") == 3 and "<failure" in junit

    # Take the failing trees and their certificate out: the same commands pass.
    _git(clone, "rm", "-q", "policies/violates.json", "policies/drops-shipped.json",
         "certificates/drops-shipped.cert.json")  # fmt: skip
    assert [run(cmd)[0] for _, cmd in gh[1:]] == [0, 0]
    assert [run(cmd)[0] for _, cmd in gl[1:]] == [0, 0]
