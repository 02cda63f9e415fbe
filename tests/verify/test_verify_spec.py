"""The spec language: parsing, binding, types, positions, and refusing Python."""

from fractions import Fraction

import numpy as np
import pytest

from xain_verify import InputError, load_schema
from xain_verify.exceptions import ParseError
from xain_verify.verify import available_specs, lang, load_spec

PARAMS = {"m_A": 1, "C_F": [4, 5], "n": 2, "d": 0.2}


def bind(text, params=PARAMS, schema="crowdnav"):
    node, src = lang.parse(text)
    return lang.bind(node, src, load_schema(schema), params)


def error(text, params=PARAMS) -> ParseError:
    with pytest.raises(ParseError) as info:
        bind(text, params)
    return info.value


def state(**cells):
    """A crowdnav state: keyword names are features, or (frame, row, col) via occ_F_R_C."""
    s = load_schema("crowdnav")
    x = np.zeros(s.n_features, dtype=np.float32)
    for k, v in cells.items():
        if k.startswith("occ_"):
            f, r, c = map(int, k[4:].split("_"))
            x[s.grid.index(f, r, c)] = v
        else:
            x[s.feature_index(k)] = v
    return x


# ------------------------------------------------------------------ meaning


def test_cell_access_ranges_and_lists():
    s = load_schema("crowdnav")
    assert "must be true or false" in str(error("count(occ[t][0..1][C_F])"))
    ir = bind("count(occ[t][0..n - 1][C_F]) >= 1")
    idx = sorted(v.index for v in ir.left.terms)
    assert idx == sorted(s.grid.index(0, r, c) for r in (0, 1) for c in (4, 5))
    ir = bind("occ[t-2][6][9] == 1")
    assert ir.left == lang.Var(s.grid.index(2, 6, 9))
    # The schema's own cell names work too (as printed by describe_path).
    assert bind("occ[t-1][r2][c5] == 1") == bind("occ[t-1][2][5] == 1")
    assert bind("count(occ[t][r0..r1][c4..c5]) >= 1") == bind("count(occ[t][0..1][C_F]) >= 1")
    assert "list" in str(error("C_F + 1 > 0"))
    # An empty range (n = 0 rows) is an empty set of cells; a backwards one is an error.
    assert bind("none(occ[t][0..n - 1][C_F])", {**PARAMS, "n": 0}).left == lang.Add(())
    assert "backwards row range" in str(error("any(occ[t][3..1][0])"))
    ir = bind("count(occ[:][0][0]) == 3")
    assert sorted(v.index for v in ir.left.terms) == [s.grid.index(f, 0, 0) for f in range(3)]


def test_evaluate_counts_moving_cells_per_frame_pair():
    ir = bind("moving_cells == 2")
    assert not lang.evaluate(ir, state(occ_0_0_0=1))  # differs t vs t-1 only: 1 change
    assert lang.evaluate(bind("moving_cells == 1"), state(occ_0_0_0=1))
    assert not lang.evaluate(ir, state(occ_0_0_0=1, occ_1_0_0=1, occ_2_0_0=1))  # still
    assert lang.evaluate(bind("moving_cells == 0"), state(occ_0_3_3=1, occ_1_3_3=1, occ_2_3_3=1))
    # A cell on at t-1 only changes twice.
    assert lang.evaluate(bind("moving_cells == 2"), state(occ_1_0_0=1))
    assert lang.evaluate(bind("moving(occ[t][0][0..1]) == 2"), state(occ_1_0_0=1, occ_0_5_5=1))


def test_arithmetic_is_exact():
    # 0.1 + 0.2 == 0.3 in the spec language (rationals), and float32 states are read exactly.
    assert lang.evaluate(bind("0.1 + 0.2 == 0.3"), state())
    x = state(goal_dist=0.1)  # float32(0.1) != 1/10
    assert not lang.evaluate(bind("goal_dist == 0.1"), x)
    assert lang.evaluate(bind("goal_dist > 0.1"), x)  # float32(0.1) rounds up
    assert lang.evaluate(
        bind("abs(goal_bearing) <= d and goal_dist * 2 - 0.2 > 0"),
        state(goal_dist=0.2, goal_bearing=-0.1),
    )


def test_action_sets_and_in():
    s = load_schema("crowdnav")
    ir = bind("prev_action in tagged(rotate-left) | {stop}")
    assert {int(c.right.value) for c in ir.values} == {
        *s.actions_with_tag("rotate-left"),
        s.action_index("stop"),
    }
    node, src = lang.parse("actions - tagged(forward) & {stop, slow-rotate-left}")
    got = lang.bind(node, src, s, {}, kind="actions")
    assert got == {s.action_index("stop"), s.action_index("slow-rotate-left")}
    assert lang.evaluate(bind("prev_action not in {stop}"), state(prev_action=2))


def test_parameters_are_read_as_written_decimals():
    ir = bind("goal_dist <= d")
    assert ir.right == lang.Const(Fraction(1, 5))


# ------------------------------------------------------------------ errors with positions


@pytest.mark.parametrize(
    ("text", "col", "words"),
    [
        ("goal_dist +", 12, "expected a value"),
        ("goal_dist >> 1", 12, "expected a value"),
        ("goal_dist = 1", 11, "compare with '=='"),
        ("(goal_dist < 1", 15, "expected ')'"),
        ("goal_dst < 1", 1, "did you mean 'goal_dist'"),
        ("moving_cells < 1 and foo", 22, "unknown name 'foo'"),
        ("true + 1 > 0", 1, "needs numbers"),
        ("tagged(stop) < 3", 1, "cannot compare an action set"),
        ("goal_dist", 1, "must be true or false"),
        ("goal_dist in 3", 14, "action set on the right"),
        ("goal_dist in {stop}", 1, "integer"),
        ("{stop} | 1 > 0", 10, "action sets on both sides"),
        ("occ[t][7][0] == 1", 8, "out of range"),
        ("occ[t-3][0][0] == 1", 5, "unknown frame"),
        ("count(goal_dist) > 1", 7, "needs grid cells"),
        ("{stpo} == 1", 2, "no action 'stpo'"),
        ("tagged(fast) == 1", 8, "no action"),
        ("1 < 2 < 3", 7, "chained"),
        ("goal_dist / goal_bearing > 1", 13, "only by a constant"),
        ("goal_dist / 0 > 1", 13, "division by zero"),
        ("abs(1, 2) > 0", 1, "takes 1 argument"),
        ("stop == 1", 1, "action or tag"),
        ("", 1, "empty"),
    ],
)
def test_errors_carry_line_and_column(text, col, words):
    err = error(text)
    assert err.where == f"1:{col}", (err.where, str(err))
    assert words in str(err)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("__import__('os').system('true')", "'__'"),
        ("goal_dist.real > 0", "attribute access"),
        ("(lambda: 1)() > 0", "'lambda' is Python"),
        ("'a' == 'a'", "strings"),
        ('"x" == 1', "strings"),
        ("goal_dist[0] > 1", "subscripts are only allowed on grid cells"),
        ("eval(1) > 0", "'eval' is Python"),
        ("open(1) > 0", "'open' is Python"),
        ("goal_dist ** 2 > 1", "not an operator"),
        ("x := 1", "not an operator"),
        ("goal_dist > 1; 1", "';'"),
        ("[1, 2] > 0", "expected a value"),
        ("getattr(goal_dist, 1) > 0", "'getattr' is Python"),
        ("True", "'True' is Python"),
        ("goal_dist > 1 if 1 else 0", "'if' is Python"),
    ],
)
def test_python_is_refused(text, words):
    err = error(text)
    assert words in str(err)


def test_python_never_runs(monkeypatch):
    import builtins

    def boom(*a, **k):  # pragma: no cover - must never be reached
        raise AssertionError("eval/compile called")

    monkeypatch.setattr(builtins, "eval", boom)
    monkeypatch.setattr(builtins, "compile", boom)
    monkeypatch.setattr(builtins, "exec", boom)
    for text in ["moving_cells < 1 and none(occ[t][0..2][C_F])", "prev_action in tagged(stop)"]:
        bind(text)
    with pytest.raises(ParseError):
        bind("__import__('os')")


# ------------------------------------------------------------------ spec files


def write(tmp_path, body: str, name="spec.toml"):
    p = tmp_path / name
    p.write_text(body)
    return p


SPEC = """name = "t"
description = "d"
schemas = ["crowdnav"]
forbidden = "tagged(stop)"
condition = "moving_cells < m_A and goal_dist > 1"

[parameters.m_A]
default = 1
description = "x"
"""


def test_shipped_specs_load_and_bind(crowdnav):
    assert set(available_specs()) >= {"freezing", "blocking", "collision", "goal-ahead-idle"}
    for name in available_specs():
        spec = load_spec(name)
        assert spec.description and spec.source and "crowdnav" in spec.schemas
        assert spec.file_hash.startswith("sha256:")
        bound = spec.bind(crowdnav)
        assert bound.forbidden


def test_shipped_defaults():
    assert load_spec("freezing").parameters == {"m_A": 1}
    assert load_spec("collision").parameters == {"C_F": [4, 5], "n": 2}
    assert load_spec("blocking").parameters == {
        "m_A": 1,
        "C_F": [4, 5],
        "n_r": 5,
        "bearing_max": 0.8,
    }


def test_error_position_is_inside_the_toml_file(tmp_path, crowdnav):
    p = write(tmp_path, SPEC.replace("goal_dist > 1", "goal_dist > foo"))
    spec = load_spec(p)
    with pytest.raises(InputError) as info:
        spec.bind(crowdnav)
    # Line 5, after `condition = "` (13 chars) and `moving_cells < m_A and goal_dist > ` (35).
    assert info.value.where == "5:49"
    assert str(p) in str(info.value)


def test_multiline_condition_positions(tmp_path):
    body = SPEC.replace(
        'condition = "moving_cells < m_A and goal_dist > 1"',
        'condition = """\nmoving_cells < m_A\n  and goal_dist >> 1\n"""',
    )
    with pytest.raises(InputError) as info:
        load_spec(write(tmp_path, body))
    assert info.value.where == "7:18"


def test_syntax_error_at_parse_time(tmp_path):
    with pytest.raises(InputError) as info:
        load_spec(write(tmp_path, SPEC.replace("goal_dist > 1", "goal_dist.x > 1")))
    assert info.value.where == "5:46"


def test_param_overrides(tmp_path):
    p = write(tmp_path, SPEC)
    assert load_spec(p, params={"m_A": "3"}).parameters == {"m_A": 3}
    assert load_spec(p, params={"m_A": 2}).parameters == {"m_A": 2}
    with pytest.raises(InputError, match="no parameter 'm_B'"):
        load_spec(p, params={"m_B": "3"})
    with pytest.raises(InputError, match="is an integer"):
        load_spec(p, params={"m_A": "1.5"})
    with pytest.raises(InputError, match="cannot read the value"):
        load_spec(p, params={"m_A": "__import__('os')"})


def test_bad_spec_files(tmp_path, crowdnav):
    cases = {
        "unknown key 'conditon'": SPEC.replace("condition =", "conditon ="),
        "missing key 'forbidden'": SPEC.replace('forbidden = "tagged(stop)"\n', ""),
        "not valid TOML": SPEC + "= broken",
        "needs a 'default'": SPEC.replace("default = 1", "value = 1"),
        "'schemas' must be": SPEC.replace('["crowdnav"]', "[]"),
    }
    for words, body in cases.items():
        with pytest.raises(InputError, match=words):
            load_spec(write(tmp_path, body))
    spec = load_spec(write(tmp_path, SPEC.replace('["crowdnav"]', '["warehouse"]')))
    with pytest.raises(InputError, match="applies to schemas warehouse") as info:
        spec.bind(crowdnav)
    assert info.value.where == "3:1"
    spec = load_spec(write(tmp_path, SPEC.replace('"tagged(stop)"', '"moving_cells"')))
    with pytest.raises(InputError, match="expected an action set"):
        spec.bind(crowdnav)
    with pytest.raises(InputError, match="unknown spec"):
        load_spec("no-such-spec")
