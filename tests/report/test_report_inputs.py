"""``report`` and ``check --html`` without a browser: bad input exits 2 with one line,
nothing is written, and the page is self-contained."""

import json
import re

import pytest
from support import REPO, run_cli

MVIPER = REPO / "trees" / "crowdnav" / "mviper.json"
HANDBUILT = REPO / "trees" / "examples" / "handbuilt.json"


@pytest.fixture(scope="module")
def check_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("check") / "report.json"
    code, _, err = run_cli("check", MVIPER, "--format", "json", "-o", out)
    assert code == 1, err
    return out


def _one_line_error(code, out, err, *, needle):
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert needle in lines[0], lines[0]


def test_check_html_writes_the_same_page(tmp_path, check_json):
    html = tmp_path / "check.html"
    code, out, err = run_cli("check", MVIPER, "--html", html, "--show", "1")
    assert code == 1, err
    assert "wrote" in err and "wrote" not in out  # stdout stays the text report
    page = html.read_text()
    doc = json.loads(check_json.read_text())
    n = sum(len(s["violations"]) for s in doc["trees"][0]["specs"])
    assert page.count('<article class="viol"') == n
    # Self-contained: no external reference of any kind.
    assert not re.search(r'(src|href)="(?!#|data:)', page)
    assert "@import" not in page and "url(http" not in page


def test_report_of_another_format_or_version(tmp_path, check_json):
    out = tmp_path / "r.html"
    _one_line_error(*run_cli("report", MVIPER, "-o", out), needle="not a check report")
    doc = json.loads(check_json.read_text())
    doc["format_version"] = 99
    bad = tmp_path / "v99.json"
    bad.write_text(json.dumps(doc))
    _one_line_error(*run_cli("report", bad, "-o", out), needle="format version")
    assert not out.exists()


def test_eval_of_another_tree(tmp_path, check_json):
    ev = tmp_path / "eval.json"
    code, _, err = run_cli(
        "eval", HANDBUILT, "--scenario", "heldout_plus", "--episodes", "1", "--seed", "10000",
        "--json", ev,
    )  # fmt: skip
    assert code == 0, err
    out = tmp_path / "r.html"
    _one_line_error(
        *run_cli("report", check_json, "--tree", MVIPER, "--eval", ev, "-o", out),
        needle="of no tree of the report",
    )
    # An eval file of another format: the report's own JSON.
    _one_line_error(
        *run_cli("report", check_json, "--tree", MVIPER, "--eval", check_json, "-o", out),
        needle="xain-eval",
    )
    assert not out.exists()


def test_replay_folder_without_replays(tmp_path, check_json):
    folder = tmp_path / "replays"
    folder.mkdir()
    (folder / "notes.json").write_text('{"format": "something-else"}')
    out = tmp_path / "r.html"
    _one_line_error(
        *run_cli("report", check_json, "--tree", MVIPER, "--replay", folder, "-o", out),
        needle="no replay file",
    )
    _one_line_error(
        *run_cli(
            "report", check_json, "--tree", MVIPER, "--replay", tmp_path / "missing", "-o", out
        ),
        needle="not a folder",
    )
    (folder / "bad.json").write_text('{"format": "xain-replay", "format_version": 1}')
    _one_line_error(
        *run_cli("report", check_json, "--tree", MVIPER, "--replay", folder, "-o", out),
        needle="bad.json",
    )
    assert not out.exists()


def test_tree_missing_or_changed(tmp_path, check_json):
    doc = json.loads(check_json.read_text())
    doc["trees"][0]["path"] = str(tmp_path / "gone.json")
    moved = tmp_path / "moved.json"
    moved.write_text(json.dumps(doc))
    out = tmp_path / "r.html"
    _one_line_error(*run_cli("report", moved, "-o", out), needle="--tree")
    # Another tree given for it is not the checked one: still not found.
    _one_line_error(*run_cli("report", moved, "--tree", HANDBUILT, "-o", out), needle="not found")
    code, _, err = run_cli("report", moved, "--tree", MVIPER, "-o", out)
    assert code == 0, err and out.exists()


def test_a_recorded_tree_outside_the_reports_folder_needs_root(tmp_path, check_json):
    out = tmp_path / "r.html"
    code, _, err = run_cli("report", check_json, "-o", out)
    assert code == 2 and "outside the folders it may name" in err and not out.exists()
    code, _, err = run_cli("report", check_json, "--root", MVIPER.parent, "-o", out)
    assert code == 0, err


def test_a_report_that_does_not_fit_its_tree_is_refused(tmp_path, check_json):
    doc = json.loads(check_json.read_text())
    spec = next(s for s in doc["trees"][0]["specs"] if s["violations"])
    spec["violations"][0]["leaf"] = 0  # the root: an internal node
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    out = tmp_path / "r.html"
    _one_line_error(*run_cli("report", bad, "--tree", MVIPER, "-o", out), needle="internal node")


def test_output_must_not_be_an_input(check_json):
    code, _, err = run_cli("report", check_json, "--tree", MVIPER, "-o", check_json)
    assert code == 2 and "-o" in err
    assert json.loads(check_json.read_text())["format"] == "xain-check-report"
