"""``xain-verify check`` end to end: exit codes, formats, certificate, bad input."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from support import REPO, run_cli

from xain_verify import TreePolicy
from xain_verify.cli import main
from xain_verify.verify import Report, _smt

BROKEN = REPO / "trees/examples/handbuilt.json"
FIXED = REPO / "trees/examples/handbuilt_repaired.json"


def test_known_freezing_leaf_exits_1_with_replayable_witness(tmp_path):
    code, out, err = run_cli("check", BROKEN, "--format", "json")
    assert code == 1, err
    doc = json.loads(out)
    assert doc["verdict"] == "violated" and doc["exit_code"] == 1
    specs = {s["name"]: s for s in doc["trees"][0]["specs"]}
    assert set(specs) == {"freezing", "blocking", "collision", "goal-ahead-idle"}
    (v,) = specs["freezing"]["violations"]
    assert v["leaf"] == 18 and v["action"] == "stop"
    # Compact witness: the non-grid features, then the occupied cells of each frame.
    assert v["witness"]["grid"] == [[4], [4], [4]] and len(v["witness"]["features"]) == 3
    tree = TreePolicy.load(BROKEN)
    (read,) = Report.from_dict(doc).trees[0].results[2].violations
    x = read.witness[None]
    assert tree.apply(x)[0] == 18 and tree.predict(x)[0] == 3
    for s in specs.values():
        assert {"leaves", "by_intervals", "z3_queries", "time_s", "unreachable"} <= set(s)


def test_repaired_exits_0_and_writes_certificate(tmp_path):
    cert = tmp_path / "cert.json"
    code, out, err = run_cli("check", FIXED, "--certificate", cert)
    assert code == 0, err
    assert "verdict: certified" in out
    doc = json.loads(cert.read_text())
    tree = TreePolicy.load(FIXED)
    (t,) = doc["trees"]
    assert t["content_hash"] == tree.content_hash
    assert t["schema_hash"] == tree.schema.hash
    assert doc["versions"]["z3"] and doc["versions"]["xain_verify"]
    names = {s["name"]: s for s in t["specs"]}
    assert names["freezing"]["parameters"] == {"m_A": 1}
    assert names["collision"]["file_hash"].startswith("sha256:")
    assert all(s["queries"]["unsat"] == s["queries"]["leaves"] == 10 for s in t["specs"])


def test_no_certificate_when_violated(tmp_path):
    cert = tmp_path / "cert.json"
    code, _, err = run_cli("check", BROKEN, "--certificate", cert)
    assert code == 1 and not cert.exists()
    assert "no certificate written" in err


def test_junit_and_output_file(tmp_path):
    out_file = tmp_path / "r.xml"
    code, out, err = run_cli("check", BROKEN, FIXED, "--format", "junit", "--output", out_file)
    assert out == ""  # the report went to the file
    assert code == 1
    root = ET.parse(out_file).getroot()
    assert root.tag == "testsuites" and root.get("tests") == "8" and root.get("failures") == "1"
    failures = root.findall(".//failure")
    assert len(failures) == 1 and "leaf 18" in failures[0].text
    assert "VIOLATED" in err  # the text summary goes to stderr when the report goes to a file


def test_spec_selection_params_and_solver_only():
    code, out, _ = run_cli("check", BROKEN, "--only-spec", "collision", "--solver-only")
    assert code == 0 and "collision" in out and "freezing (" not in out and "solver only" in out
    # With m_A = 2 the freezing leaf stays (it is perfectly still).
    code, out, _ = run_cli("check", BROKEN, "--only-spec", "freezing", "--param", "freezing.m_A=2")
    assert code == 1 and "m_A=2" in out and "leaf 18" in out
    code, out, _ = run_cli("check", BROKEN, "--only-spec", REPO / "specs/freezing.toml", "--first")
    assert code == 1 and "leaf 18" in out


def test_param_errors_point_at_the_command_line():
    code, _, err = run_cli("check", BROKEN, "--param", "freezing.m_X=2")
    assert code == 2 and "error: --param freezing.m_X=2: spec 'freezing' has no parameter" in err
    assert "its parameters are: m_A" in err
    code, _, err = run_cli("check", BROKEN, "--param", "freezing.m_A=1.5")
    assert code == 2 and "error: --param freezing.m_A=1.5: parameter 'm_A' is an integer" in err
    code, _, err = run_cli("check", BROKEN, "--param", "goal-ahead-idle.bearing_max=nan")
    assert code == 2 and "--param goal-ahead-idle.bearing_max=nan: " in err and "finite" in err


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--param", "freezing.m_X=2"], "has no parameter 'm_X'"),
        (["--param", "freezing.m_A=[1"], "cannot read the value"),
        (["--param", "freezing.m_A=nan"], "is an integer, got nan"),
        (["--param", "goal-ahead-idle.d_min=inf"], "finite"),
        (["--param", "nospec.m_A=1"], "--param nospec.m_A=1: names spec 'nospec'"),
        (["--param", "m_A=1"], "--param m_A=1: expected SPEC.NAME=VALUE"),
        (["--param", "freezing.m_A="], "expected SPEC.NAME=VALUE"),
        (["--only-spec", "nosuch"], "unknown spec"),
        (["--timeout", "0"], "--timeout: must be more than 0"),
        (["--timeout", "-1"], "--timeout: must be more than 0"),
        (["--timeout", "inf"], "--timeout: expected a finite number"),
        (["--timeout", "nan"], "--timeout: expected a finite number"),
        (["--timeout", "1e999"], "--timeout: expected a finite number"),
        (["--timeout", "soon"], "--timeout: expected a number"),
        (["--show", "-1"], "--show: must be at least 0"),
        (["--show", "many"], "--show: expected an integer"),
        (["--show", "1.5"], "--show: expected an integer"),
        (["-o", ""], "-o is an empty path"),
        (["-o", "/nonexistent-dir/r.json"], "the folder of -o does not exist"),
        (["-o", "/tmp"], "-o exists and is not a regular file"),
        (["-o", str(BROKEN)], "would overwrite the input"),
        (["-o", str(REPO / "specs/freezing.toml")], "would overwrite the input"),
        (["--certificate", str(BROKEN)], "--certificate would overwrite the input"),
        (
            ["--only-spec", "freezing", "--certificate", str(REPO / "specs/freezing.toml")],
            "overwrite",
        ),
        (["-o", "/tmp/xain-same.json", "--certificate", "/tmp/xain-same.json"], "overwrite"),
    ],
)
def test_bad_arguments_exit_2(args, words):
    before = {p: p.read_bytes() for p in (BROKEN, REPO / "specs/freezing.toml")}
    code, out, err = run_cli("check", BROKEN, *args)
    assert code == 2, (out, err)
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert out == "" and {p: p.read_bytes() for p in before} == before


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--param", "freezing.m_A=-5"], "spec 'freezing' with m_A=-5 is vacuous: no state"),
        (["--param", "freezing.m_A=0"], "spec 'freezing' with m_A=0 is vacuous"),
        (["--param", "collision.C_F=[]"], "spec 'collision' with C_F=[] is vacuous"),
    ],
)
def test_vacuous_specs_are_refused_before_any_work(tmp_path, args, words):
    cert = tmp_path / "cert.json"
    code, _, err = run_cli("check", FIXED, *args, "--certificate", cert, "-o", tmp_path / "r")
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert not cert.exists() and not (tmp_path / "r").exists()


def test_vacuous_forbidden_set_is_refused(tmp_path):
    p = tmp_path / "none.toml"
    p.write_text(
        'name = "none"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'forbidden = "{stop} - {stop}"\ncondition = "true"\n'
    )
    code, _, err = run_cli("check", FIXED, "--only-spec", p)
    assert code == 2 and "its forbidden set is empty" in err


def test_bad_spec_file_exit_2_with_line_and_column(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(
        'name = "bad"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'forbidden = "tagged(stop)"\ncondition = "moving_cells < 1 and __import__(1)"\n'
    )
    code, _, err = run_cli("check", BROKEN, "--only-spec", p)
    assert code == 2 and f"{p}:5:35:" in err
    p.write_text(p.read_text().replace("__import__(1)", "goal_dist.real > 0"))
    code, _, err = run_cli("check", BROKEN, "--only-spec", p)
    assert code == 2 and f"{p}:5:44:" in err and "attribute access" in err
    p.write_text(p.read_text().replace("goal_dist.real > 0", "tagged(stop) > 1"))
    code, _, err = run_cli("check", BROKEN, "--only-spec", p)
    assert code == 2 and f"{p}:5:35:" in err and "cannot compare an action set" in err
    p.write_text(p.read_text().replace('["crowdnav"]', '["warehouse"]'))
    code, _, err = run_cli("check", BROKEN, "--only-spec", p)
    assert code == 2 and f"{p}:3:1:" in err and "not 'crowdnav'" in err


def test_bad_tree_exit_2(tmp_path):
    p = tmp_path / "t.json"
    p.write_text("{")
    code, _, err = run_cli("check", p)
    assert code == 2 and "not valid JSON" in err


def test_timeout_exits_3_in_process(tmp_path, monkeypatch, capsys):
    p = tmp_path / "rel.toml"
    p.write_text(
        'name = "rel"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'forbidden = "actions"\ncondition = "goal_dist * goal_bearing >= 100"\n'
    )
    monkeypatch.setattr(_smt.Session, "query", lambda self, *a, **k: ("unknown", "timeout"))
    cert = tmp_path / "cert.json"
    code = main(
        [
            "check",
            str(FIXED),
            "--only-spec",
            str(p),
            "--timeout",
            "0.001",
            "--certificate",
            str(cert),
        ]
    )
    assert code == 3 and not cert.exists()
    out = capsys.readouterr().out
    assert "UNDECIDED" in out and "verdict: undecided (exit 3)" in out


def test_show_limits_the_text_report(tmp_path):
    # The unrepaired tree with m_A = 200 (any state is "still"): still one stop leaf, so
    # use a spec violated on many leaves instead: forward anywhere.
    p = tmp_path / "any.toml"
    p.write_text(
        'name = "any"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'forbidden = "tagged(forward)"\ncondition = "true"\n'
    )
    code, out, _ = run_cli("check", FIXED, "--only-spec", p, "--show", "2")
    assert code == 1
    assert out.count("    leaf ") == 2 and "3 more violating leaves" in out
    code, out, _ = run_cli("check", FIXED, "--only-spec", p, "--show", "all")
    assert out.count("    leaf ") == 5 and "more violating" not in out
    code, _, err = run_cli("check", FIXED, "--show", "many")
    assert code == 2 and "--show" in err


def test_default_specs_follow_each_trees_schema(tmp_path):
    tiny = TreePolicy(
        schema=REPO / "tests/data/verify_tiny.toml",
        left=[-1],
        right=[-1],
        feature=[-1],
        threshold=[0],
        action=[1],
    )
    tiny_path = tmp_path / "tiny.json"
    tiny.save(tiny_path)
    # No shipped spec is written for verify-tiny: bad input, not a silent pass.
    schema = REPO / "tests/data/verify_tiny.toml"
    code, _, err = run_cli("check", tiny_path, "--schema", schema)
    assert code == 2 and "no shipped or configured spec applies to schema 'verify-tiny'" in err
    # An explicit spec for crowdnav on the tiny tree: exit 2 naming the schemas line.
    code, _, err = run_cli("check", tiny_path, "--schema", schema, "--only-spec", "freezing")
    lines = (REPO / "specs/freezing.toml").read_text().splitlines()
    line = next(n for n, text in enumerate(lines, 1) if text.startswith("schemas ="))
    assert code == 2 and f"freezing.toml:{line}:1:" in err and "not 'verify-tiny'" in err
    # A spec written for it works.
    spec = tmp_path / "tiny-stop.toml"
    spec.write_text(
        'name = "tiny-stop"\ndescription = "d"\nschemas = ["verify-tiny"]\n'
        'forbidden = "{stop}"\ncondition = "moving_cells == 0"\n'
    )
    code, out, _ = run_cli("check", tiny_path, "--schema", schema, "--only-spec", spec)
    assert code == 1 and "leaf 0: stop" in out


def test_grid_drawing_of_the_witness():
    code, out, _ = run_cli("check", BROKEN, "--only-spec", "freezing", "--grid")
    assert code == 1
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("r")]
    rows = [r for r in rows if len(r) == 4 and r[0][1:].isdigit()]
    assert [r[0] for r in rows] == [f"r{k}" for k in range(6, -1, -1)]
    # Column 4 (-24..0 deg, just right of straight ahead) is occupied in all three frames
    # of the nearest ring; columns are drawn left to right, i.e. column 9 first.
    assert rows[-1][1:] == [".....#...."] * 3
    assert all(set("".join(r[1:])) == {"."} for r in rows[:-1])


HARD = "count(occ[t][:][:]) * count(occ[t-1][:][:]) * count(occ[t-2][:][:]) == 12167"


def test_ctrl_c_stops_a_z3_query_exits_130_and_writes_nothing(tmp_path):
    # A nonlinear count condition z3 works on for minutes (its first query is the
    # vacuity test over the whole domain); z3 catches SIGINT itself while it solves.
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "hard.toml"
    spec.write_text(
        'name = "hard"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        f'forbidden = "actions"\ncondition = "{HARD}"\n'
    )
    out, cert = tmp_path / "r.json", tmp_path / "c.json"
    args = ["check", FIXED, "--only-spec", spec, "--timeout", "600", "-o", out, "--format", "json"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "xain_verify", *map(str, [*args, "--certificate", cert])],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        # Wait until z3 is loaded (on a busy machine start-up alone can take a second).
        while "libz3" not in Path(f"/proc/{proc.pid}/maps").read_text():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(1.0)
        assert proc.poll() is None  # still solving
        proc.send_signal(signal.SIGINT)
        # The query may run for 600 s: ending within the timeout is stopping, not finishing.
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.toml"]


@pytest.mark.parametrize("reason", ["canceled", "interrupted from keyboard"])
def test_a_canceled_z3_answer_is_an_interrupt_not_unknown(tmp_path, monkeypatch, capsys, reason):
    p = tmp_path / "rel.toml"
    p.write_text(
        'name = "rel"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'forbidden = "actions"\ncondition = "goal_dist * goal_bearing >= 1"\n'
    )
    monkeypatch.setattr(_smt.Session, "query", lambda self, *a, **k: ("unknown", reason))
    out = tmp_path / "r.json"
    code = main(["check", str(FIXED), "--only-spec", str(p), "--timeout", "60", "-o", str(out)])
    assert code == 130 and not out.exists()
    assert "interrupted" in capsys.readouterr().err


def test_canceled_after_the_timeout_is_a_timeout(tmp_path, monkeypatch):
    # Some z3 versions say "canceled" when the timeout stops a query: undecided, exit 3.
    import time

    def slow(self, *a, **k):
        time.sleep(0.02)
        return ("unknown", "canceled")

    p = tmp_path / "rel.toml"
    p.write_text(
        'name = "rel"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'forbidden = "actions"\ncondition = "goal_dist * goal_bearing >= 1"\n'
    )
    monkeypatch.setattr(_smt.Session, "query", slow)
    assert main(["check", str(FIXED), "--only-spec", str(p), "--timeout", "0.01"]) == 3


def test_check_imports_only_what_it_needs():
    # Start-up time: a check decided by intervals loads neither z3 nor the exporters,
    # scikit-learn, the simulator or the trainer (benchmarks/verify.py times it).
    import subprocess
    import sys

    code = (
        "import sys, contextlib, io\n"
        "from xain_verify.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    rc = main(['check', {str(BROKEN)!r}])\n"
        "print(rc, ' '.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    rc, modules = out.stdout.split(" ", 1)
    loaded = set(modules.split())
    assert rc == "1" and "xain_verify.verify._engine" in loaded
    heavy = {"z3", "sklearn", "scipy", "gymnasium", "torch", "matplotlib", "pybullet"}
    heavy |= {"xain_verify.model._export", "xain_verify.model._sklearn", "xain_verify.sim"}
    assert not heavy & loaded, heavy & loaded


def test_text_report_escapes_control_characters_from_files(tmp_path):
    # A spec name and a tree file name carrying terminal escapes: printed escaped.
    p = tmp_path / "esc.toml"
    p.write_text(
        'name = "fake\\u001b[2K\\rCERTIFIED"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        'forbidden = "{stop}"\ncondition = "moving_cells < 1"\n'
    )
    tree = tmp_path / "t\x1b[31m.json"
    tree.write_bytes(BROKEN.read_bytes())
    code, out, _ = run_cli("check", tree, "--only-spec", p, "--format", "text")
    assert code == 1
    assert "\x1b" not in out and "\r" not in out
    assert "fake\\x1b[2K\\rCERTIFIED" in out and "t\\x1b[31m.json" in out
    code, out, _ = run_cli("check", tree, "--only-spec", p, "--format", "junit")
    assert "\x1b" not in out and "\\x1b[2K" in out


def test_many_z3_queries_get_a_progress_bar_only_on_a_terminal(capsys):
    from tqdm import tqdm

    from xain_verify.verify._engine import PROGRESS_QUERIES, _progress

    few = list(range(PROGRESS_QUERIES - 1))
    assert _progress(few, name="s") is few
    bar = _progress(list(range(PROGRESS_QUERIES)), name="freezing")
    assert isinstance(bar, tqdm) and list(bar) == list(range(PROGRESS_QUERIES))
    # Under pytest stderr is no terminal: tqdm leaves the bar out, reports stay clean.
    assert bar.disable and "z3 queries" not in capsys.readouterr().err
