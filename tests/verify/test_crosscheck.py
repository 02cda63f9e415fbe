"""``check --cross-check cvc5`` and ``--emit-smt2``: a second solver re-decides every leaf.

The planted-bug tests make the interval engine certify a violating leaf (or z3
answer a leaf wrongly) and show that the cross-check catches it: exit 3, the
leaf named with both answers, no certificate.
"""

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import z3

from xain_verify import TreePolicy
from xain_verify.cli import main
from xain_verify.verify import _crosscheck, _engine, _smtlib, check, load_spec

REPO = Path(__file__).resolve().parents[2]
BROKEN = REPO / "trees/examples/handbuilt.json"  # freezing: leaf 18 stops in a still scene
FIXED = REPO / "trees/examples/handbuilt_repaired.json"  # certified for every shipped spec


@pytest.fixture
def planted(monkeypatch):
    """The interval engine certifies the first violating leaf it finds (a planted bug;
    the vacuity test, one box, is left alone)."""
    original = _engine.Program.decide_split

    def buggy(self, LO, HI, **kw):
        status, W, n = original(self, LO, HI, **kw)
        sat = np.flatnonzero(status == _engine.SAT)
        if sat.size and kw.get("rows") is not None:
            status = status.copy()
            status[sat[0]] = _engine.UNSAT
            W = W[1:]
        return status, W, n

    monkeypatch.setattr(_engine.Program, "decide_split", buggy)


def test_planted_bug_is_caught_by_the_cross_check(planted, tmp_path, capsys):
    cert = tmp_path / "cert.json"
    # Without the cross-check the bug certifies the violating tree.
    assert main(["check", str(BROKEN), "--only-spec", "freezing"]) == 0
    capsys.readouterr()
    code = main(
        ["check", str(BROKEN), "--only-spec", "freezing", "--cross-check", "cvc5",
         "--certificate", str(cert)]
    )  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 3
    assert "spec 'freezing', leaf 18: xain-verify says unsat" in out
    assert "cvc5 says sat, state {" in out and "cross-check FAILED" in out
    assert "no certificate written (the cross-check failed)" in err
    assert not cert.exists()


def test_planted_bug_fails_verify_certificate(monkeypatch, tmp_path, capsys):
    # A certificate made while the engine was buggy is re-verified with the cross-check.
    cert = tmp_path / "cert.json"
    original = _engine.Program.decide_split

    def buggy(self, LO, HI, **kw):
        status, W, n = original(self, LO, HI, **kw)
        if kw.get("rows") is None:  # the vacuity test
            return status, W, n
        return np.where(status == _engine.SAT, _engine.UNSAT, status), W[:0], n

    monkeypatch.setattr(_engine.Program, "decide_split", buggy)
    assert main(["check", str(BROKEN), "--only-spec", "freezing", "--certificate", str(cert)]) == 0
    assert main(["verify-certificate", str(cert)]) == 0  # the same bug re-certifies it
    capsys.readouterr()
    assert main(["verify-certificate", str(cert), "--cross-check", "cvc5"]) == 3
    out = capsys.readouterr().out
    assert "leaf 18" in out and "NOT verified: the cvc5 cross-check failed" in out


def test_planted_z3_bug_is_caught(monkeypatch, capsys):
    """z3's side: every leaf to z3 (--solver-only), which is made to answer unsat."""
    monkeypatch.setattr(_engine, "_solve", lambda *a, **k: ("unsat", None))
    code = main(["check", str(BROKEN), "--only-spec", "freezing", "--solver-only",
                 "--cross-check", "cvc5"])  # fmt: skip
    assert code == 3
    assert "leaf 18: xain-verify says unsat" in capsys.readouterr().out


def test_agreement_records_the_solvers_in_the_certificate(tmp_path, capsys):
    cert = tmp_path / "cert.json"
    assert main(["check", str(FIXED), "--cross-check", "cvc5", "--certificate", str(cert)]) == 0
    assert "cvc5 1." in capsys.readouterr().out
    doc = json.loads(cert.read_text())
    z3_entry, cvc5_entry = doc["solvers"]
    assert z3_entry == {"name": "z3", "version": z3.get_version_string(), "role": "decided"}
    assert cvc5_entry["name"] == "cvc5" and cvc5_entry["agreed"] is True
    assert cvc5_entry["leaves"] == 40  # 10 leaves x 4 specs
    assert main(["verify-certificate", str(cert), "--cross-check", "cvc5"]) == 0
    assert "agrees on all 40 leaf verdicts" in capsys.readouterr().out


def test_violations_agree_both_ways(capsys):
    assert main(["check", str(BROKEN), "--cross-check", "cvc5"]) == 1
    out = capsys.readouterr().out
    assert "agrees on all 40 leaf verdicts (1 witnesses evaluated independently)" in out


def test_solver_not_installed_exits_2(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(__import__("sys").modules, "cvc5", None)
    out = tmp_path / "r.json"
    code = main(["check", str(FIXED), "--cross-check", "cvc5", "--format", "json", "-o", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "install `xain-verify[cvc5]`" in err and err.count("\n") == 1
    assert not out.exists()  # before any work
    cert = tmp_path / "c.json"
    assert main(["check", str(FIXED), "--certificate", str(cert)]) == 0
    assert main(["verify-certificate", str(cert), "--cross-check", "cvc5"]) == 2


def test_unknown_solver_is_a_usage_error(capsys):
    assert main(["check", str(FIXED), "--cross-check", "bitwuzla"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_solver_unknown_exits_3_and_certifies_nothing(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(_crosscheck._Script, "check", lambda self, text: "unknown")
    cert = tmp_path / "cert.json"
    code = main(["check", str(FIXED), "--cross-check", "cvc5", "--certificate", str(cert)])
    assert code == 3 and not cert.exists()
    assert "cvc5 undecided" in capsys.readouterr().out


def test_emit_smt2_files_are_decided_by_two_solvers(tmp_path, capsys):
    folder = tmp_path / "smt"
    assert main(["check", str(BROKEN), "--emit-smt2", str(folder)]) == 1
    rows = (folder / "index.tsv").read_text().splitlines()[1:]
    assert len(rows) == 16  # 4 + 5 + 1 + 5 + ... leaves with a forbidden action
    statuses = {}
    for row in rows:
        rel, _, spec, leaf, status = row.split("\t")
        text = (folder / rel).read_text()
        assert f"(set-info :status {status})" in text
        s = z3.Solver()
        s.from_string(text)
        assert str(s.check()) == status, rel
        statuses[(spec, int(leaf))] = status
    assert statuses[("freezing", 18)] == "sat"
    # cvc5 re-decides each file as written (no xain-verify code in the loop).
    script = _crosscheck._Script(10.0)
    for row in rows[:4]:
        rel, *_, status = row.split("\t")
        body = [
            ln
            for ln in (folder / rel).read_text().splitlines()
            if not ln.startswith(("(set-logic", "(set-option", "(get-model", "(exit"))
        ]
        assert script.check("(push 1)\n" + "\n".join(body)) == status
        script.run("(pop 1)")


@pytest.mark.parametrize("kind", ["file", "not-empty", "under-a-file"])
def test_emit_smt2_bad_folder_exits_2(tmp_path, capsys, kind):
    target = tmp_path / "out"
    if kind == "file":
        target.write_text("keep me")
    elif kind == "not-empty":
        target.mkdir()
        (target / "keep.smt2").write_text("keep me")
    else:
        (tmp_path / "f").write_text("keep me")
        target = tmp_path / "f" / "sub"
    assert main(["check", str(BROKEN), "--emit-smt2", str(target)]) == 2
    err = capsys.readouterr().err
    assert "--emit-smt2" in err and err.count("\n") == 1
    if kind != "under-a-file":
        assert "keep me" in (target if kind == "file" else target / "keep.smt2").read_text()


def test_rational_evaluator_on_a_leaf_query():
    tree = TreePolicy.load(BROKEN)
    spec = load_spec("freezing")
    (v,) = check(tree, [spec]).trees[0].results[0].violations
    text = _smtlib.leaf_query(tree, spec.bind(tree.schema), v.leaf)
    assert _smtlib.evaluate(text, v.witness)
    moved = v.witness.copy()
    moved[3 + 4] = 1 - moved[3 + 4]  # occ[t][r0][c4] changes: a moving cell
    assert not _smtlib.evaluate(text, moved)
    # The witness sits inside the region, not on the assume's edge (goal_dist > 0.3)...
    assert v.witness[0] > np.float32(0.3)
    edge = v.witness.copy()
    edge[0] = np.float32(0.3)  # 0.30000001192...: the smallest float32 goal_dist > 0.3
    assert _smtlib.evaluate(text, edge)
    below = v.witness.copy()
    below[0] = np.nextafter(np.float32(0.3), np.float32(0))  # goal_dist <= 0.3: assume fails
    assert not _smtlib.evaluate(text, below)
    with pytest.raises(ValueError, match="unsupported"):
        _smtlib.evaluate("(declare-const x0 Int)(assert (bvadd x0 x0))", v.witness)
    with pytest.raises(ValueError, match="unknown symbol"):
        _smtlib.evaluate("(assert (= y 0))", v.witness)


def test_ieee_rounding_matches_numpy():
    rng = np.random.default_rng(3)
    values = np.concatenate(
        [
            rng.standard_normal(2000) * 10.0 ** rng.integers(-45, 39, 2000),
            [3.4028235677973366e38, 3.4028235e38 * 1.0000001, 1e-46, 2.0**-149 * 0.5, 0.1],
        ]
    )
    for x in values.tolist():
        with np.errstate(over="ignore"):
            expected = float(np.float32(x))
        assert _smtlib._round(Fraction(x), 8, 24) == expected, x


def test_float32_boundary_thresholds_in_the_encoding():
    """``x <= t`` for a float64 ``t`` between float32 values: the file and the tree agree."""
    from xain_verify import load_schema

    schema = load_schema("crowdnav")
    t = float(np.float32(1.5)) + 2.0**-30  # above float32(1.5), below its float32 successor
    tree = TreePolicy(schema=schema, left=[1, -1, -1], right=[2, -1, -1], feature=[0, -1, -1],
                      threshold=[t, 0, 0], action=[-1, 3, 3])  # fmt: skip
    spec = load_spec("freezing").bind(schema)
    enc = _smtlib.TreeEncoding(tree, spec)
    x = np.zeros(schema.n_features)
    for v in (1.5, float(np.nextafter(np.float32(1.5), np.float32(2)))):
        x[0] = v
        leaf = int(tree.apply(x[None])[0])
        assert _smtlib.holds([enc.test(0, True)], x) == (leaf == 1)
        assert _smtlib.holds([enc.test(0, False)], x) == (leaf == 2)
