"""One bad tree among several: every other tree's results survive in every format (23.5)."""

import json
import xml.etree.ElementTree as ET

import pytest
from support import REPO, cli

from xain_verify.verify import load_report

HANDBUILT = REPO / "trees/examples/handbuilt.json"


@pytest.fixture
def trees(tmp_path):
    ok = tmp_path / "ok.json"
    ok.write_bytes(HANDBUILT.read_bytes())
    edited = tmp_path / "edited.json"
    edited.write_bytes(HANDBUILT.read_bytes()[:300])  # truncated by an editor
    return ok, edited


@pytest.mark.parametrize("order", ["good-first", "bad-first"])
def test_junit_holds_the_good_tree_and_an_error_for_the_bad_one(trees, tmp_path, capsys, order):
    ok, edited = trees if order == "good-first" else trees[::-1]
    out = tmp_path / "x.xml"
    code, _, err = cli(capsys, "check", ok, edited, "--format", "junit", "-o", out)
    assert code == 2
    assert "edited.json" in err and "not valid JSON" in err
    root = ET.fromstring(out.read_text())
    suites = {s.get("name"): s for s in root.iter("testsuite")}
    good = next(s for n, s in suites.items() if n.endswith("ok.json"))
    bad = next(s for n, s in suites.items() if n.endswith("edited.json"))
    assert {c.get("name") for c in good.iter("testcase")} >= {"freezing", "collision"}
    assert good.find("testcase[@name='freezing']/failure") is not None
    assert bad.find("testcase/error").get("type") == "bad-input"
    assert root.get("errors") == "1"


def test_sarif_json_and_text_hold_both(trees, tmp_path, capsys):
    ok, edited = trees
    sarif = tmp_path / "x.sarif"
    assert cli(capsys, "check", ok, edited, "--format", "sarif", "-o", sarif)[0] == 2
    run = json.loads(sarif.read_text())["runs"][0]
    assert any(r["ruleId"] == "freezing" for r in run["results"])
    inv = run["invocations"][0]
    assert inv["executionSuccessful"] is False and inv["exitCode"] == 2
    (note,) = inv["toolExecutionNotifications"]
    assert note["level"] == "error" and "not valid JSON" in note["message"]["text"]

    report = tmp_path / "x.json"
    assert cli(capsys, "check", ok, edited, "--format", "json", "-o", report)[0] == 2
    back = load_report(report)
    assert len(back.trees) == 1 and back.trees[0].verdict == "violated"
    assert [e.path for e in back.errors] == [str(edited)]
    assert back.verdict == "error" and back.exit_code == 2

    text = tmp_path / "x.txt"
    assert cli(capsys, "check", ok, edited, "-o", text)[0] == 2
    body = text.read_text()
    assert "freezing (m_A=1): VIOLATED" in body and "edited.json: ERROR, not checked" in body


def test_no_certificate_and_one_line_when_every_tree_is_bad(trees, tmp_path, capsys):
    _, edited = trees
    out = tmp_path / "x.xml"
    code, _, err = cli(capsys, "check", edited, "--format", "junit", "-o", out)
    assert code == 2 and err.count("\n") == 1 and not out.exists()
    cert = tmp_path / "c.json"
    code, _, err = cli(capsys, "check", *trees, "--certificate", cert)
    assert code == 2 and not cert.exists()
