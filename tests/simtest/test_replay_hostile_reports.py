"""Reports are untrusted: every hostile edit of one gives exit 2 and one line, never exit 3.

Issue 23.11: a report is validated against the tree it is used with (layout, leaf
ids, witness routing) before any of it is replayed, and a FIFO or /dev/zero as the
report is refused at once.
"""

import json
import os
import re
import subprocess
import sys

import pytest
from support import REPO, cli, run_cli

HANDBUILT = REPO / "trees/examples/handbuilt.json"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    path = tmp_path_factory.mktemp("hostile") / "r.json"
    code, _, err = run_cli("check", HANDBUILT, "--format", "json", "-o", path)
    assert code == 1, err
    return json.loads(path.read_text())


def _freezing(doc):
    return next(s for s in doc["trees"][0]["specs"] if s["name"] == "freezing")


def _witness_value(doc, text):
    raw = json.dumps(doc)  # the first witness's first feature, whatever its value
    return re.sub(r'"features": \[[^,\]]+', f'"features": [{text}', raw, count=1)


def _set(key, value):
    def edit(doc):
        _freezing(doc)["violations"][0][key] = value
        return json.dumps(doc)

    return edit


def _short_names(doc):
    doc["trees"][0]["feature_names"] = doc["trees"][0]["feature_names"][:3]
    doc["trees"][0].pop("grid")
    return json.dumps(doc)


def _no_names(doc):
    doc["trees"][0]["feature_names"] = []
    return json.dumps(doc)


HOSTILE = {
    "witness-1e400": (lambda d: _witness_value(d, "1e400"), "out of range"),
    "witness-huge-int": (lambda d: _witness_value(d, "1" + "0" * 400), "not a float32"),
    "witness-float32-overflow": (lambda d: _witness_value(d, "1e39"), "not a float32"),
    "leaf-10**30": (_set("leaf", 10**30), f"leaf id {10**30} is not a node"),
    "leaf-minus-1": (_set("leaf", -1), "leaf id -1 is not a node"),
    "leaf-internal": (_set("leaf", 0), "leaf id 0 is an internal node"),
    # Leaf 17 is a leaf of the tree, but the witness routes to leaf 18.
    "leaf-misrouted": (_set("leaf", 17), "routes to leaf 18, not to leaf 17"),
    "action-wrong": (_set("action", "forward"), "but leaf 18 picks 'stop'"),
    "short-feature-names": (_short_names, "feature"),
    "no-feature-names": (_no_names, "expected a list of feature names"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_hostile_report_exits_2_with_one_line(case, report, tmp_path, capsys):
    edit, message = HOSTILE[case]
    bad = tmp_path / "bad.json"
    bad.write_text(edit(json.loads(json.dumps(report))))
    code, out, err = cli(capsys, "replay", HANDBUILT, "--report", bad, "--backend", "fast")
    assert code == 2, out + err
    assert message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err and str(bad) in err


def test_show_json_on_a_tree_with_an_infinite_provenance_number_exits_2(tmp_path, capsys):
    doc = json.loads(HANDBUILT.read_text())
    doc["provenance"]["score"] = 1.0
    bad = tmp_path / "t.json"
    bad.write_text(json.dumps(doc).replace('"score": 1.0', '"score": 1e400'))
    code, out, err = cli(capsys, "show", bad, "--json")
    assert code == 2 and "out of range" in err and err.count("\n") == 1, out + err


@pytest.mark.parametrize("command", ["replay", "verify-certificate", "check", "show"])
def test_a_fifo_or_dev_zero_is_refused_at_once(command, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for source in (fifo, "/dev/zero"):
        if command == "replay":
            args = ["replay", HANDBUILT, "--report", source]
        elif command == "verify-certificate":
            args = ["verify-certificate", source, HANDBUILT]
        else:
            args = [command, source]
        proc = subprocess.run(
            [sys.executable, "-m", "xain_verify", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=60,  # a hang fails here instead of blocking the suite
        )
        assert proc.returncode == 2, proc.stderr
        assert "not a regular file" in proc.stderr and proc.stderr.count("\n") == 1
