"""The gate another repository adopts: project configuration, spec selection that never drops
a spec silently, portable certificates, and certificates that bind what they claim."""

import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest
from support import REPO, run_cli

from xain_verify.cli import main

FIXED = REPO / "trees/examples/handbuilt_repaired.json"
BROKEN = REPO / "trees/examples/handbuilt.json"
SHIPPED = ["blocking", "collision", "freezing", "goal-ahead-idle"]
# A custom spec both hand-built trees pass.
CUSTOM = """name = "front-left-no-forward"
description = "do not drive forward into the occupied cell ahead-left"
schemas = ["crowdnav"]
condition = "any(occ[t][0][5])"
forbidden = "tagged(forward)"

[repair]
description = "turn away from it"

[[repair.rules]]
action = "rotate-right"
"""


def _run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def project(tmp_path):
    """A scratch project: trees in policies/, one custom spec, a configuration naming both."""
    (tmp_path / "policies").mkdir()
    shutil.copy(FIXED, tmp_path / "policies/passes.json")
    shutil.copy(BROKEN, tmp_path / "policies/freezes.json")
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs/mine.toml").write_text(CUSTOM)
    (tmp_path / "xain-verify.toml").write_text(
        'specs = ["specs/"]\n[parameters]\n"freezing.m_A" = 1\n'
        '[[trees]]\nglob = "policies/*.json"\nschema = "crowdnav"\n'
    )
    return tmp_path


def test_naming_a_spec_adds_it_the_shipped_ones_still_run(tmp_path):
    spec = tmp_path / "mine.toml"
    spec.write_text(CUSTOM)
    code, out, _ = run_cli("check", BROKEN, "--spec", spec, "--certificate", tmp_path / "c.json")
    assert code == 1 and "freezing (m_A=1): VIOLATED" in out and "front-left-no-forward" in out
    assert not (tmp_path / "c.json").exists()


def test_only_spec_says_which_shipped_specs_were_not_checked(tmp_path, capsys):
    cert = tmp_path / "c.json"
    code, out, _ = _run(capsys, "check", BROKEN, "--only-spec", "collision", "--certificate", cert)
    assert code == 0
    assert "shipped specs NOT checked: blocking, freezing, goal-ahead-idle" in out
    doc = json.loads(cert.read_text())
    assert doc["trees"][0]["shipped_not_checked"] == ["blocking", "freezing", "goal-ahead-idle"]
    assert [s["name"] for s in doc["trees"][0]["specs"]] == ["collision"]
    code, out, err = _run(capsys, "verify-certificate", cert)
    assert code == 0 and "shipped specs NOT checked: blocking, freezing" in out + err
    code, out, _ = _run(capsys, "verify-certificate", cert, "--require-shipped")
    assert code == 1 and "changed: shipped specs NOT checked: blocking, freezing" in out


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--spec", "freezing", "--only-spec", "collision"], "not allowed with argument"),
        (["--only-spec", "freezing", "--only-spec", "SAME"], "two specs are named 'freezing'"),
        (["--spec", "SAME"], "has the name of a shipped spec"),
    ],
)
def test_selection_mistakes_exit_2(tmp_path, args, words):
    same = tmp_path / "freezing.toml"
    same.write_text((REPO / "specs/freezing.toml").read_text() + "# mine\n")
    args = [str(same) if a == "SAME" else a for a in args]
    code, _, err = run_cli("check", FIXED, *args)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err


def test_the_configuration_chooses_specs_trees_and_is_overridden(project):
    code, out, err = run_cli("check", cwd=project)  # the configured globs: both trees
    assert code == 1, err
    assert "policies/freezes.json" in out and "policies/passes.json" in out
    assert out.count("front-left-no-forward") == 2  # the configured spec, on both trees
    code, out, _ = run_cli("check", "policies/passes.json", "--no-config", cwd=project)
    assert code == 0 and "front-left-no-forward" not in out
    (project / "other.toml").write_text('[parameters]\n"freezing.m_A" = "x"\n')
    code, _, err = run_cli("check", "policies/passes.json", "--config", "other.toml", cwd=project)
    assert code == 2 and 'other.toml:2:1: parameters."freezing.m_A"' in err, err
    (project / "xain-verify.toml").write_text('specs = ["nope/"]\n')
    code, _, err = run_cli("check", "policies/passes.json", cwd=project)
    assert code == 2 and "xain-verify.toml:1:1: specs[0]: spec file or folder nope/" in err


def test_select_checks_tree_files_only_and_says_so(project, tmp_path):
    other = project / "table.json"
    other.write_text('{"format": "xain-table"}')
    code, out, err = run_cli("check", "--select", "table.json", "policies/passes.json", cwd=project)
    assert code == 0, err
    assert "1 of 2 file(s) are not tree files" in err and "table.json" in err
    assert "policies/passes.json" in out
    code, _, err = run_cli("check", "--select", "table.json", cwd=project)
    assert code == 0 and "no tree files among the 1 file(s) given; nothing checked" in err


def _git(cwd, *args):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True)


def test_a_certificate_verifies_in_a_fresh_clone_elsewhere(project, tmp_path_factory):
    cert = project / "passes.cert.json"
    code, _, err = run_cli("check", "policies/passes.json", "--certificate", cert, cwd=project)
    assert code == 0, err
    doc = json.loads(cert.read_text())
    (tree,) = doc["trees"]
    assert tree["path"] == "policies/passes.json"
    specs = {s["name"]: s for s in tree["specs"]}
    assert specs["front-left-no-forward"]["path"] == "specs/mine.toml"
    assert specs["freezing"]["shipped"] is True and specs["freezing"]["path"] == "freezing.toml"
    assert not any(str(project) in s["path"] for s in specs.values())
    _git(project, "init", "-q")
    _git(project, "add", ".")
    _git(project, "-c", "user.email=a@b.c", "-c", "user.name=a", "commit", "-qm", "x")
    clone = tmp_path_factory.mktemp("elsewhere") / "clone"
    _git(clone.parent, "clone", "-q", str(project), str(clone))
    shutil.rmtree(project)  # nothing of the first checkout is left to find
    code, out, err = run_cli("verify-certificate", "passes.cert.json", cwd=clone)
    assert code == 0, (out, err)
    # The configured spec is required: a certificate without it fails in this project.
    code, out, _ = run_cli(
        "verify-certificate", "passes.cert.json", "--require", "specs/mine.toml", cwd=clone
    )
    assert code == 0
    (clone / "specs/extra.toml").write_text(CUSTOM.replace("front-left", "extra"))
    code, out, _ = run_cli("verify-certificate", "passes.cert.json", cwd=clone)
    assert code == 1 and "required spec 'extra-no-forward'" in out, out


def test_fix_records_the_tree_path(project):
    code, out, err = run_cli(
        "fix", "policies/freezes.json", "-o", "policies/fixed.json", "--certificate", "f.cert.json",
        cwd=project,
    )  # fmt: skip
    assert code == 0, (out, err)
    doc = json.loads((project / "f.cert.json").read_text())
    assert doc["trees"][0]["path"] == "policies/fixed.json"
    assert "front-left-no-forward" in {s["name"] for s in doc["trees"][0]["specs"]}
    code, out, err = run_cli("verify-certificate", "f.cert.json", cwd=project)
    assert code == 0, (out, err)


# --- forgeries (issue 23, item 9): each is exit 1, naming what was forged ------------------


@pytest.fixture(scope="module")
def cert_a(tmp_path_factory):
    d = tmp_path_factory.mktemp("forge")
    shutil.copy(FIXED, d / "a.json")
    shutil.copy(BROKEN, d / "b.json")
    assert main(["check", str(d / "a.json"), "--certificate", str(d / "a.cert.json")]) == 0
    return d


def _forge(d, edit):
    doc = json.loads((d / "a.cert.json").read_text())
    edit(doc)
    path = d / "forged.json"
    path.write_text(json.dumps(doc))
    return path


def _spec(doc, name):
    return next(s for s in doc["trees"][0]["specs"] if s["name"] == name)


def _to_b_without_freezing(doc):
    from xain_verify import TreePolicy

    t = doc["trees"][0]
    t["content_hash"] = TreePolicy.load(BROKEN).content_hash
    t["path"] = t["path"].replace("a.json", "b.json")
    t["specs"] = [s for s in t["specs"] if s["name"] != "freezing"]


def _set(name, key, value):
    def edit(doc):
        target = _spec(doc, name) if name else doc["trees"][0]
        *path, last = key.split(".")
        for k in path:
            target = target[k]
        target[last] = value

    return edit


def _freezing_is_collision(doc):
    s, c = _spec(doc, "freezing"), _spec(doc, "collision")
    s.update(shipped=False, path=str(REPO / "specs" / c["path"]), file_hash=c["file_hash"],
             parameters=c["parameters"])  # fmt: skip


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (_to_b_without_freezing, "shipped_not_checked: says [], but the shipped specs for schema "
         "'crowdnav' not covered are ['freezing']"),
        (_freezing_is_collision, "name: says 'freezing', but its file collision.toml is spec "
         "'collision'"),
        (_set("freezing", "queries.leaves", 11), "queries.leaves says 11, the re-check counts 10"),
        (_set("freezing", "queries.z3", 3), "queries.z3 says 3"),
        (_set("freezing", "queries.unreachable", 1), "queries.unreachable says 1"),
        (_set("freezing", "non_vacuous", False), "non_vacuous says False, the re-check finds True"),
        (_set(None, "nodes", 21), "trees[0].nodes: says 21, the tree has 19"),
        (_set(None, "leaves", 9), "trees[0].leaves: says 9, the tree has 10"),
        (_set(None, "schema", "warehouse"), "schema: says 'warehouse', the tree's schema is"),
    ],
    ids=["other-tree-drop-freezing", "name-of-other-file", "leaves", "z3", "unreachable",
         "non-vacuous", "nodes", "tree-leaves", "schema"],
)  # fmt: skip
def test_each_forgery_exits_1_naming_it(cert_a, capsys, edit, words):
    forged = _forge(cert_a, edit)
    code, out, err = _run(capsys, "verify-certificate", forged, "--specs", REPO / "specs")
    assert code == 1, (out, err)
    assert words in out, out
    assert "NOT verified" in out


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (_set(None, "nodes", 1e400), "out of range"),
        (lambda doc: doc.update(format_version=3.0), "unknown certificate format version 3.0"),
        (lambda doc: doc.update(format_version=4), "unknown certificate format version 4"),
        (lambda doc: doc.update(time_s=math.nan), "NaN is not allowed"),
    ],
)
def test_unknown_versions_and_non_finite_numbers_are_refused(cert_a, capsys, edit, words):
    forged = _forge(cert_a, edit)
    text = forged.read_text().replace("Infinity", "1e400")
    Path(forged).write_text(text)
    code, _, err = _run(capsys, "verify-certificate", forged)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err


# --- domain assumptions tied to the env's configuration (issue 21, item 6) ------------------

DOMAIN = """name = "freezing-tol"
description = "freezing, with the goal tolerance as a domain parameter"
schemas = ["crowdnav"]
condition = "moving_cells < 1"
forbidden = "tagged(stop)"
assume = "goal_dist > goal_tolerance"

[parameters.goal_tolerance]
default = 0.3
description = "the env's goal tolerance: no policy acts within it of the goal"
env = "goal_tolerance"
covers = "larger"
"""


@pytest.fixture
def domain_cert(tmp_path):
    (tmp_path / "tol.toml").write_text(DOMAIN)
    cert = tmp_path / "c.json"
    code, _, err = run_cli("check", FIXED, "--spec", tmp_path / "tol.toml", "--certificate", cert)
    assert code == 0, err
    return cert


def test_the_certificate_records_the_assumed_env_value(domain_cert, tmp_path):
    doc = json.loads(domain_cert.read_text())
    spec = next(s for s in doc["trees"][0]["specs"] if s["name"] == "freezing-tol")
    assert spec["domain"] == {
        "goal_tolerance": {"env": "goal_tolerance", "value": 0.3, "covers": "larger"}
    }
    deploy = tmp_path / "deploy.toml"
    deploy.write_text("goal_tolerance = 0.5\n")
    assert run_cli("verify-certificate", domain_cert, "--env-config", deploy)[0] == 0
    deploy.write_text("goal_tolerance = 0.1\n")
    code, out, _ = run_cli("verify-certificate", domain_cert, "--env-config", deploy)
    assert code == 1 and "env goal_tolerance = 0.1 is outside the assumption goal_tolerance = 0.3 " \
        "of spec 'freezing-tol'" in out, out  # fmt: skip


def test_eval_warns_and_strict_refuses_an_env_outside_the_certificate(domain_cert, tmp_path):
    pytest.importorskip("pybullet")
    deploy = tmp_path / "deploy.toml"
    deploy.write_text("goal_tolerance = 0.1\n")
    args = ["eval", FIXED, "--scenario", "stage1", "--episodes", "1", "--certificate", domain_cert,
            "--env-config", deploy]  # fmt: skip
    code, _, err = run_cli(*args)
    assert code == 0 and "warning: certificate" in err and "goal_tolerance = 0.1" in err, err
    code, _, err = run_cli(*args, "--strict")
    assert code == 2 and "the certificate does not cover this env" in err, err
    assert len(err.strip().splitlines()) == 1
    deploy.write_text("goal_tolerance = 0.5\n")
    code, _, err = run_cli(*args, "--strict")
    assert code == 0 and "warning" not in err, err
    deploy.write_text("action_set = 6\n")
    code, _, err = run_cli(*args)
    assert code == 2 and "'action_set' is not a configuration of CrowdNavEnv" in err, err


def test_a_domain_parameter_is_declared_properly(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(DOMAIN.replace('covers = "larger"', 'covers = "bigger"'))
    code, _, err = run_cli("check", FIXED, "--only-spec", bad)
    assert code == 2 and "goal_tolerance.covers: 'covers' is one of larger, smaller" in err, err
