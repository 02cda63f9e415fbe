"""The engine on the hand-built trees, float32 boundaries, z3 paths, timeouts, replay."""

import numpy as np
import pytest
from sklearn.tree import DecisionTreeClassifier
from support import REPO

from xain_verify import ExitCode, TreePolicy, load_schema
from xain_verify.exceptions import InternalCheckError
from xain_verify.model import from_sklearn
from xain_verify.verify import _intervals, _smt, check, load_spec
from xain_verify.verify import lang as E

SHIPPED = ["freezing", "blocking", "collision", "goal-ahead-idle"]


@pytest.fixture(scope="module")
def handbuilt():
    return TreePolicy.load(REPO / "trees/examples/handbuilt.json")


@pytest.fixture(scope="module")
def repaired():
    return TreePolicy.load(REPO / "trees/examples/handbuilt_repaired.json")


def spec_file(tmp_path, condition, forbidden, name="t"):
    p = tmp_path / f"{name}.toml"
    p.write_text(
        f'name = "{name}"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        f"condition = '{condition}'\nforbidden = '{forbidden}'\n"
    )
    return load_spec(p)


def results(report):
    return {r.name: r for r in report.trees[0].results}


def test_handbuilt_has_exactly_the_known_freezing_leaf(handbuilt):
    report = check([handbuilt])
    assert report.exit_code == ExitCode.VIOLATED
    res = results(report)
    assert set(res) == set(SHIPPED)
    assert res["freezing"].violating_leaves == [18]
    assert all(res[n].verdict == "certified" for n in SHIPPED if n != "freezing")
    v = res["freezing"].violations[0]
    assert v.action == "stop" and v.found_by == "intervals"
    assert report.trees[0].leaf_path(v) == ["occ[t][r0][c4] > 0.5", "occ[t-1][r0][c4] > 0.5"]
    # The witness is a full state that replays: leaf 18, stop, perfectly still.
    x = np.array(v.witness, dtype=np.float32)
    assert x.shape == (handbuilt.schema.n_features,)
    assert handbuilt.apply(x[None])[0] == 18
    assert handbuilt.schema.action_names[handbuilt.predict(x[None])[0]] == "stop"
    g = handbuilt.schema.grid
    frames = [x[g.indices(f)] for f in range(3)]
    assert np.array_equal(frames[0], frames[1]) and np.array_equal(frames[1], frames[2])
    nonzero = report.trees[0].nonzero(v.witness)
    assert nonzero["occ[t][r0][c4]"] == 1 and "goal_dist" in nonzero


def test_repaired_twin_is_certified_in_both_modes(repaired):
    for solver_only in (False, True):
        report = check([repaired], solver_only=solver_only)
        assert report.exit_code == ExitCode.OK
        assert {r.verdict for r in report.trees[0].results} == {"certified"}
    res = results(check([repaired], solver_only=True))
    assert all(r.z3_queries == r.leaves for r in res.values())


def test_solver_only_agrees_on_the_handbuilt_tree(handbuilt):
    a, b = results(check([handbuilt])), results(check([handbuilt], solver_only=True))
    for name in SHIPPED:
        assert a[name].verdict == b[name].verdict
        assert a[name].violating_leaves == b[name].violating_leaves
    assert b["freezing"].violations[0].found_by == "z3"
    assert a["freezing"].z3_queries == 0  # intervals decide the shipped specs


@pytest.fixture(scope="module")
def fitted():
    schema = load_schema("crowdnav")
    rng = np.random.default_rng(3)
    X = schema.sample(3000, random_state=rng)
    g = schema.grid
    still = rng.random(3000) < 0.5
    X[np.ix_(still, g.indices(1).ravel())] = X[np.ix_(still, g.indices(0).ravel())]
    X[np.ix_(still, g.indices(2).ravel())] = X[np.ix_(still, g.indices(0).ravel())]
    y = rng.integers(0, schema.n_actions, 3000)
    clf = DecisionTreeClassifier(max_leaf_nodes=40, random_state=0).fit(X, y)
    return from_sklearn(clf, schema=schema)


def test_solver_only_agrees_on_a_fitted_tree(fitted, tmp_path):
    specs = [load_spec(n) for n in SHIPPED] + [
        spec_file(
            tmp_path,
            "moving_cells <= 3 and goal_dist * goal_bearing >= 2",
            "tagged(forward)",
            "rel",
        ),
        spec_file(
            tmp_path,
            "moving_cells + goal_dist <= 1.5 and goal_bearing - prev_action >= -2",
            "tagged(forward)",
            "lin",
        ),
        spec_file(
            tmp_path,
            "moving(occ[:][0..2][3..6]) == 2 or prev_action in tagged(left)",
            "{stop}",
            "mix",
        ),
    ]
    a = results(check([fitted], specs))
    b = results(check([fitted], specs, solver_only=True))
    for name in a:
        assert a[name].violating_leaves == b[name].violating_leaves, name
        assert a[name].verdict == b[name].verdict
    assert a["rel"].z3_queries > 0  # a product: the intervals leave it to z3
    assert a["lin"].z3_queries == 0 and a["lin"].violations  # linear: decided by intervals
    # ... but only its relational part: the moving count is independent and decided by intervals.
    assert a["rel"].violations
    assert {v.found_by for v in a["rel"].violations} == {"intervals+z3"}


def test_float32_thresholds_no_false_alarm(handbuilt, tmp_path):
    # Leaf 9 (forward) has goal_bearing <= 0.3 in float64, i.e. <= float32_floor(0.3) < 0.3.
    # Exact-real reasoning over the float64 threshold would report goal_bearing = 0.3.
    bound_only = spec_file(tmp_path, "goal_bearing >= 0.3", "{forward}", "b")
    relational = spec_file(
        tmp_path, "goal_bearing + goal_dist >= 0.3 and goal_dist <= 0", "{forward}", "r"
    )
    below = spec_file(tmp_path, "goal_bearing >= 0.29999998", "{forward}", "below")
    for solver_only in (False, True):
        res = results(check([handbuilt], [bound_only, relational, below], solver_only=solver_only))
        assert res["b"].verdict == "certified"
        assert res["r"].verdict == "certified"
        assert res["below"].violating_leaves == [9]
        w = res["below"].violations[0].witness
        assert np.float32(w[1]) == np.nextafter(np.float32(0.3), np.float32(0))
    # Linear over real features: decided exactly by intervals (z3 in --solver-only).
    assert results(check([handbuilt], [relational]))["r"].z3_queries == 0


def test_z3_witness_that_is_not_float32_is_requeried(handbuilt, tmp_path):
    # goal_bearing == 0.1 has a real solution but no float32 one: z3's model (0.1)
    # snaps to no valid state, and the exact float32 re-query proves UNSAT.
    spec = spec_file(
        tmp_path, "goal_bearing + goal_dist == 0.1 and goal_dist <= 0", "{forward}", "eq"
    )
    for solver_only in (False, True):
        r = results(check([handbuilt], [spec], solver_only=solver_only))["eq"]
        assert r.verdict == "certified"
        assert r.outcome == "vacuous"  # no float32 state satisfies the condition anywhere
    # The real query, then the float32 portfolio (simple values, then the lattice).
    assert r.z3_queries > 1
    spec = spec_file(
        tmp_path, "goal_bearing + goal_dist == 0.25 and goal_dist <= 0", "{forward}", "eq2"
    )
    for solver_only in (False, True):
        r = results(check([handbuilt], [spec], solver_only=solver_only))["eq2"]
        assert r.violating_leaves == [9]
        assert r.violations[0].witness[1] == 0.25


def test_first_stops_at_one_violation(fitted):
    full = results(check([fitted], ["freezing"]))["freezing"]
    assert len(full.violations) > 1
    one = results(check([fitted], ["freezing"], first=True))["freezing"]
    assert len(one.violations) == 1 and one.stopped_at_first
    assert one.violating_leaves[0] in full.violating_leaves


def test_unknown_is_undecided_never_certified(handbuilt, tmp_path, monkeypatch):
    spec = spec_file(tmp_path, "goal_bearing * goal_dist >= 100", "actions", "hard")
    monkeypatch.setattr(_smt.Session, "query", lambda self, *a, **k: ("unknown", "timeout"))
    report = check([handbuilt], [spec], timeout=0.001)
    r = results(report)["hard"]
    assert r.verdict == "undecided" and report.exit_code == ExitCode.UNDECIDED
    assert len(r.undecided) == handbuilt.n_leaves
    assert "timeout" in r.undecided[0].reason


def test_real_z3_timeout_is_undecided(handbuilt, tmp_path):
    # Nonlinear integer arithmetic that z3 cannot finish in a millisecond.
    cond = "prev_action * prev_action * prev_action * goal_dist * goal_dist == 2 * goal_bearing * goal_bearing * goal_bearing + 7 * prev_action * goal_dist + 13"
    spec = spec_file(tmp_path, cond, "actions", "nl")
    r = results(check([handbuilt], [spec], timeout=0.001))["nl"]
    assert r.verdict in ("undecided", "violated")  # never certified on a timeout
    if r.verdict == "undecided":
        assert "canceled" in r.undecided[0].reason or "timeout" in r.undecided[0].reason


def test_witness_mismatch_is_an_internal_error(handbuilt, monkeypatch):
    # A witness builder that returns the box's corner unchanged: the condition is false there.
    monkeypatch.setattr(_intervals.Program, "_build", lambda self, c, lo, hi, *a: lo * 0)
    with pytest.raises(InternalCheckError, match="does not replay"):
        check([handbuilt], ["freezing"])


def test_unreachable_leaves_are_unsat(tmp_path):
    schema = load_schema("crowdnav")
    # goal_dist <= -1 is outside the domain [0, 20]: its stop leaf is unreachable.
    tree = TreePolicy(
        schema=schema,
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[0, -1, -1],
        threshold=[-1.0, 0, 0],
        action=[-1, 3, 2],
    )
    for solver_only in (False, True):
        r = results(check([tree], ["freezing"], solver_only=solver_only))["freezing"]
        assert r.verdict == "certified"
        assert r.unreachable == 1


def test_intervals_claim_only_what_is_exact(crowdnav):
    # Two atoms sharing free variables: intervals must not claim SAT or UNSAT wrongly.
    node, src = E.parse("count(occ[t][0][0..1]) == 1 and occ[t][0][0] + 2 * occ[t][0][1] == 2")
    prog = _intervals.Program(E.bind(node, src, crowdnav, {}), crowdnav)
    lo = np.zeros((1, crowdnav.n_features))
    hi = np.ones((1, crowdnav.n_features))
    lo[0, :3], hi[0, :3] = 0, 0
    assert prog.decide(lo, hi)[0] in (_intervals.SAT, _intervals.UNKNOWN)
    w = prog.witness(lo[0], hi[0])
    if w is not None:
        assert E.evaluate(E.bind(node, src, crowdnav, {}), w.astype(np.float32))


@pytest.fixture(scope="module")
def crowdnav():
    return load_schema("crowdnav")


def test_check_validates_its_arguments(handbuilt):
    assert check(handbuilt, "freezing").verdict == "violated"  # single tree and spec
    with pytest.raises(TypeError, match="TreePolicy"):
        check(["trees/examples/handbuilt.json"])
    with pytest.raises(ValueError, match="timeout"):
        check([handbuilt], timeout=0)
    with pytest.raises(ValueError, match="paths"):
        check([handbuilt], paths=["a", "b"])


@pytest.mark.slow
def test_benchmark_quick_runs_and_agrees(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench", REPO / "benchmarks/verify.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert "1559 nodes" in out and "verdicts identical" in out and "MISMATCH" not in out


@pytest.mark.parametrize(
    ("condition", "verdict"),
    [
        # A sum of float32 values is dyadic: never 1/10 (truly UNSAT).
        ("goal_dist + goal_bearing == 0.1", "certified"),
        # 2 * 0.5: truly SAT, with real solutions like 3.33 * 0.3 that are not float32.
        ("goal_dist * goal_bearing == 1", "violated"),
        ("moving_cells + goal_dist <= 1", "violated"),
    ],
)
def test_relational_float32_cases_are_decided(handbuilt, tmp_path, condition, verdict):
    from fractions import Fraction

    spec = spec_file(tmp_path, condition, "actions", "rel")
    bound = spec.bind(handbuilt.schema)
    # The default mode at the 1 s per leaf; --solver-only (all features in z3, a
    # cross-check) with its default timeout, so that a loaded machine does not make it exit 3.
    for solver_only, timeout in ((False, 1), (True, 10)):
        r = results(check([handbuilt], [spec], timeout=timeout, solver_only=solver_only))["rel"]
        assert r.verdict == verdict and not r.undecided, (solver_only, r.undecided)
        for v in r.violations:
            x = np.array(v.witness, dtype=np.float32)
            assert E.evaluate(bound.condition, x)
            if "*" in condition:
                assert Fraction(float(x[0])) * Fraction(float(x[1])) == 1


@pytest.mark.parametrize("threshold", [-1e39, 1e39, 3.5e38, -3.5e38, 3.4028235e38])
@pytest.mark.parametrize("feature", [0, 1, 2, 3])
def test_thresholds_beyond_float32_range(threshold, feature):
    # float32(threshold) overflows: one side of the split is unreachable (an inf bound).
    schema = load_schema("crowdnav")
    tree = TreePolicy(
        schema=schema,
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[feature, -1, -1],
        threshold=[threshold, 0, 0],
        action=[-1, 3, 3],
    )
    got = {
        so: results(check([tree], ["freezing"], solver_only=so))["freezing"] for so in (False, True)
    }
    assert got[False].violating_leaves == got[True].violating_leaves == [1 if threshold > 0 else 2]
    assert got[False].unreachable == got[True].unreachable == 1
