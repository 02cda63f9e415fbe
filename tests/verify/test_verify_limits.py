"""Bounded input in the spec language: every bad constant, nesting or length exits 2 fast.

Each case goes through the real CLI (``main``, in process so that the time is the
tool's own work, not the interpreter's start-up) and must exit 2 with a one-line
``FILE:LINE:COL`` error, never a traceback or a RecursionError, within 1 s.
"""

import re
import time

import pytest
from support import REPO, run_cli

from xain_verify.cli import main

TREE = REPO / "trees/examples/handbuilt.json"


def spec(tmp_path, condition, params=""):
    p = tmp_path / "s.toml"
    p.write_text(
        'name = "s"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        f"condition = '{condition}'\nforbidden = 'actions'\n{params}"
    )
    return p


def exits_2_fast(capsys, *args, where=True):
    # CPU time of this process: the tool's own work, whatever else the machine runs.
    t0 = time.process_time()
    code = main(["check", str(TREE), *map(str, args)])
    elapsed = time.process_time() - t0
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert elapsed < 1.0, elapsed
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "Recursion" not in err
    if where:
        assert re.search(r"s\.toml:\d+:\d+: ", err), err
    return err


@pytest.mark.parametrize(
    ("condition", "words", "col"),
    [
        ("1e999999999 > goal_dist", "out of range", 1),
        ("goal_dist < 1e-999999999", "out of range", 13),
        ("goal_dist < 1e41", "out of range", 13),
        ("goal_dist < 1" + "0" * 200, "more than 120 digits", 13),
        ("goal_dist < 1e" + "9" * 5000, "out of range", 13),
        ("goal_dist < \uff11", "unexpected character", 13),  # fullwidth 1
        ("goal_dist < \u0663", "unexpected character", 13),  # Arabic-Indic 3
        ("goal_dist < 1\u0663", "unexpected character", 14),
        ("prev_action == \u0661\u0662", "unexpected character", 16),
        ("(" * 1000 + "goal_dist > 1" + ")" * 1000, "nested more than", 41),
        ("not " * 2000 + "goal_dist > 1", "nested more than", 157),
        ("goal_dist > " + "-" * 3000 + "1", "nested more than", 52),
        ("goal_dist > " + "1 * " * 500 + "1", "nested more than", 171),
        ("goal_dist > " + "abs(" * 600 + "1" + ")" * 600, "nested more than", None),
        ("goal_dist > " + "1 + " * 20000 + "1", "longer than", None),
        ("goal_dist > " + " * ".join(["1e-50"] * 30), "constant too large", None),
        ("goal_dist * " + " * ".join(["1e-50"] * 30) + " > 1", "constants too large", None),
    ],
)
def test_bad_condition_exits_2_fast(tmp_path, capsys, condition, words, col):
    err = exits_2_fast(capsys, "--only-spec", spec(tmp_path, condition))
    assert words in err
    if col is not None:
        assert f"s.toml:4:{col + 13}: " in err, err  # `condition = '` is 13 characters


def test_long_flat_sums_and_conjunctions_are_fine(tmp_path, capsys):
    # Chains are flat: 2000 terms or 500 conjuncts need no recursion per operator.
    cond = "goal_dist + " + " + ".join(["count(occ[t][0][0])"] * 400) + " >= 0"
    cond2 = " and ".join(["goal_dist >= 0"] * 500)
    for c in (cond, cond2):
        t0 = time.process_time()
        code = main(["check", str(TREE), "--only-spec", str(spec(tmp_path, c)), "--show", "0"])
        assert code == 1, capsys.readouterr().err
        assert time.process_time() - t0 < 10  # CPU seconds


@pytest.mark.parametrize(
    ("default", "words"),
    [
        ("1" + "0" * 60, "out of range"),
        ("1e300", "out of range"),
        ("1e-300", "out of range"),
        ("inf", "not a finite number"),
        ("-inf", "not a finite number"),
        ("nan", "not a finite number"),
        ("[" + ", ".join(["4"] * 2000) + "]", "at most 1024 elements"),
        ("[4, " + "9" * 50 + "]", "out of range"),
    ],
)
def test_bad_parameter_default_exits_2(tmp_path, capsys, default, words):
    p = spec(tmp_path, "goal_dist > d", f"\n[parameters.d]\ndefault = {default}\n")
    err = exits_2_fast(capsys, "--only-spec", p, where=False)
    assert words in err and "parameters.d" in err


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("1e300", "out of range"),
        ("inf", "not a finite number"),
        ("nan", "not a finite number"),
        ("1" + "0" * 5000, "cannot read the value"),
        ("1" * 20000, "cannot read the value"),
    ],
)
def test_bad_parameter_override_exits_2(tmp_path, capsys, value, words):
    p = spec(tmp_path, "goal_dist > d", "\n[parameters.d]\ndefault = 0.5\n")
    err = exits_2_fast(capsys, "--only-spec", p, "--param", f"s.d={value}", where=False)
    assert words in err


def test_huge_literal_through_the_console_script(tmp_path):
    # The real process: exit 2, one line, no hang (the 20-character condition).
    code, _, err = run_cli("check", TREE, "--only-spec", spec(tmp_path, "1e999999999 > goal_dist"))
    assert code == 2 and "out of range" in err and len(err.strip().splitlines()) == 1
