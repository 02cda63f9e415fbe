"""``xain-verify verify-certificate``: a certificate re-verified, changes named, bad input."""

import json
import shutil

import pytest
from support import REPO, run_cli

FIXED = REPO / "trees/examples/handbuilt_repaired.json"
BROKEN = REPO / "trees/examples/handbuilt.json"


@pytest.fixture
def certified(tmp_path):
    """A copy of the repaired tree and a spec file, certified."""
    shutil.copy(FIXED, tmp_path / "t.json")
    text = (REPO / "specs/freezing.toml").read_text()
    (tmp_path / "mine.toml").write_text(text.replace('name = "freezing"', 'name = "mine"'))
    code, _, err = run_cli(
        "check", tmp_path / "t.json", "--only-spec", tmp_path / "mine.toml", "--only-spec", "collision",
        "--param", "mine.m_A=2", "--certificate", tmp_path / "c.json",
    )  # fmt: skip
    assert code == 0, err
    return tmp_path


def verify(folder, *args):
    return run_cli("verify-certificate", folder / "c.json", *args)


def test_certificate_records_format_and_non_vacuity(certified):
    doc = json.loads((certified / "c.json").read_text())
    assert doc["format"] == "xain-certificate" and doc["format_version"] == 3
    specs = {s["name"]: s for s in doc["trees"][0]["specs"]}
    assert specs["mine"]["parameters"] == {"m_A": 2}
    assert all(s["non_vacuous"] is True for s in specs.values())


def test_unchanged_certificate_verifies(certified):
    code, out, err = verify(certified)
    assert code == 0, (out, err)
    assert "verified: the tree, spec files and parameters match" in out
    code, out, _ = verify(certified, certified / "t.json")
    assert code == 0


def test_changed_tree_is_named(certified):
    shutil.copy(BROKEN, certified / "t.json")
    code, out, _ = verify(certified)
    assert code == 1 and "t.json changed: sha256:" in out and "NOT verified" in out


def test_changed_spec_file_is_named(certified):
    p = certified / "mine.toml"
    p.write_text(p.read_text() + "\n# edited\n")
    code, out, _ = verify(certified)
    assert code == 1 and "changed: spec file" in out and "mine.toml changed" in out


def test_changed_parameter_is_named(certified):
    doc = json.loads((certified / "c.json").read_text())
    doc["trees"][0]["specs"][0]["parameters"] = {"m_X": 2}
    (certified / "c.json").write_text(json.dumps(doc))
    code, out, _ = verify(certified)
    assert code == 1 and "changed: parameters of spec" in out and "m_X" in out


def test_other_tool_version_warns_and_fails_with_strict(certified):
    doc = json.loads((certified / "c.json").read_text())
    doc["versions"]["z3"] = "4.0.0"
    (certified / "c.json").write_text(json.dumps(doc))
    code, _, err = verify(certified)
    assert code == 0 and "warning: z3 version" in err and "certified with 4.0.0" in err
    code, out, _ = verify(certified, "--strict")
    assert code == 1 and "changed: z3 version" in out


def test_specs_dir_finds_the_spec_files_by_name(certified, tmp_path_factory):
    other = tmp_path_factory.mktemp("elsewhere")
    shutil.copy(certified / "mine.toml", other / "mine.toml")
    shutil.copy(REPO / "specs/collision.toml", other / "collision.toml")
    (certified / "mine.toml").unlink()
    code, out, err = verify(certified, "--specs", other)
    assert code == 0, (out, err)


@pytest.mark.parametrize(
    ("setup", "words"),
    [
        (lambda d: (d / "c.json").write_text((d / "c.json").read_text()[:200]), "not valid JSON"),
        (
            lambda d: (d / "c.json").write_text(
                (d / "c.json").read_text().replace('"format_version": 3', '"format_version": 9')
            ),
            "format_version: unknown certificate format version 9",
        ),
        (lambda d: (d / "c.json").write_text("[]"), "not a certificate"),
        (lambda d: (d / "mine.toml").unlink(), "specs[0].path: spec file mine.toml of spec 'mine'"),
    ],
)
def test_bad_input_exits_2_with_one_line(certified, setup, words):
    setup(certified)
    code, out, err = verify(certified)
    assert code == 2, (out, err)
    assert words in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_wrong_tree_exits_2(certified):
    code, _, err = verify(certified, BROKEN)
    assert code == 2 and "this certificate is for /" in err


def test_broken_spec_file_in_specs_dir_exits_2(certified, tmp_path_factory):
    other = tmp_path_factory.mktemp("broken")
    (other / "mine.toml").write_text("name = [")
    shutil.copy(REPO / "specs/collision.toml", other / "collision.toml")
    code, _, err = verify(certified, "--specs", other)
    assert code == 2 and "mine.toml" in err and "not valid TOML" in err
