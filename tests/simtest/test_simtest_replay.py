"""Witness replay: realising check witnesses as scenes, their consequence, and the CLI."""

import re

import numpy as np
import pytest
from support import REPO, run_cli

from xain_verify import TreePolicy, load_schema
from xain_verify.sim import CrowdNavEnv
from xain_verify.simtest._replay import realise, realise_in_box, replay

HANDBUILT = REPO / "trees/examples/handbuilt.json"
AT_REST = REPO / "tests/data/freezing-at-rest.toml"


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    d = tmp_path_factory.mktemp("reports")
    out = {}
    for name, extra in [("default", []), ("rest", ["--only-spec", AT_REST])]:
        path = d / f"{name}.json"
        code, _, err = run_cli("check", HANDBUILT, *extra, "--format", "json", "-o", path)
        assert code == 1, err
        out[name] = path
    return out


def test_the_freezing_witness_at_rest_replays_and_stays_frozen(reports, tmp_path):
    plot = tmp_path / "replay.png"
    code, out, err = run_cli(
        "replay", HANDBUILT, "--report", reports["rest"], "--steps", "50", "--plot", plot,
        "--root", AT_REST.parent,  # the report names this spec file: allowed explicitly
    )  # fmt: skip
    assert code == 0, out + err
    assert "observation equals the witness cell for cell" in out
    assert "the tree picks stop, as reported" in out
    assert "stays frozen for 50 steps (moves 0.000 m, turns 0.000 rad)" in out
    assert plot.stat().st_size > 1000


def test_the_default_freezing_witness_is_not_realisable_with_the_reason(reports):
    code, out, _ = run_cli("replay", HANDBUILT, "--report", reports["default"], "--exact")
    assert code == 1
    # The shipped specs assume goal_dist > 0.3, so the goal is not the reason (the witness
    # sits inside the leaf's box, 10.15 m, not on the assume's edge); the motion is: no
    # action from t-2 to t-1 explains occ[r0][c4] lit at t and occ[r1][c4] free at t-1.
    (dist,) = re.findall(r"'goal_dist': ([0-9.e+-]+)", out)
    assert float(dist) > 1.0
    assert "not realisable: frames inconsistent with the motion" in out
    code, out, _ = run_cli("replay", HANDBUILT, "--report", reports["default"], "--all", "--exact")
    assert code == 1
    assert "realisable and reproduced: 0 of 1 witnesses" in out


def test_an_unrealisable_witness_is_replayed_by_a_state_of_its_leaf(reports):
    # Leaf 18 (stop, an obstacle ahead at t and t-1) allows any previous action: rotating
    # on the spot keeps the obstacle in its cell, a still scene the robot freezes in.
    code, out, err = run_cli("replay", HANDBUILT, "--report", reports["default"], "--steps", "20")
    assert code == 0, out + err
    assert "the witness is not realisable: frames inconsistent with the motion" in out
    assert "replaying instead a state of leaf 18 on which freezing's condition holds" in out
    assert "observation equals the searched state cell for cell" in out
    assert "the tree picks stop, as reported" in out
    assert "stays frozen for 20 steps" in out
    code, out, _ = run_cli("replay", HANDBUILT, "--report", reports["default"], "--all")
    assert code == 0
    assert "realisable and reproduced: 1 of 1 witnesses (1 by a state of the witness's leaf)" in out


def test_searched_states_lie_in_the_leaf_and_violate_the_spec(tmp_path):
    from xain_verify.verify import lang, load_report, load_spec

    mviper = REPO / "trees/crowdnav/mviper.json"
    tree = TreePolicy.load(mviper)
    path = tmp_path / "m.json"
    code, _, err = run_cli(
        "check", mviper, "--only-spec", "collision", "--format", "json", "-o", path
    )
    assert code == 1, err
    result = load_report(path).trees[0].results[0]
    condition = load_spec("collision").bind(tree.schema).condition
    searched = 0
    for v in result.violations[:12]:
        box = tree.leaf_boxes(domain=True, leaves=[v.leaf])
        r = realise_in_box(v.witness, box.low[0], box.high[0], schema=tree.schema)
        if not r.realisable:
            continue
        x = r.state.astype(np.float64)
        assert ((box.low[0] <= x) & (x <= box.high[0])).all()
        assert tree.apply(r.state[None])[0] == v.leaf
        # The witness's obstacles at t are all there.
        t = tree.schema.grid.indices(0)
        assert (r.state[t] >= v.witness[t]).all()
        out = replay(
            tree, v.witness, v.action, steps=5, backend="fast", leaf=v.leaf, condition=condition
        )
        assert out["realisable"] and out["observation_equal"], out
        assert lang.evaluate_batch(condition, out["state"][None])[0]
        searched += out["searched"]
    assert searched >= 6


def test_no_search_when_the_spec_file_changed(tmp_path):
    spec = tmp_path / "freezing.toml"
    spec.write_text((REPO / "specs/freezing.toml").read_text())
    report = tmp_path / "r.json"
    assert (
        run_cli("check", HANDBUILT, "--only-spec", spec, "--format", "json", "-o", report)[0] == 1
    )
    spec.write_text(spec.read_text() + "\n# edited\n")
    code, out, _ = run_cli("replay", HANDBUILT, "--report", report, "--backend", "fast")
    assert code == 1
    assert "not realisable" in out and "is gone or has changed since" in out


def test_goal_reached_is_a_reason():
    schema = load_schema("crowdnav")
    w = np.zeros(schema.n_features, np.float32)
    r = realise(w, schema=schema)
    assert not r.realisable and r.reason.startswith("goal already reached")
    w[0], w[2] = 1.0, 2.5
    assert "not an action index" in realise(w, schema=schema).reason


def test_ring_zero_is_realisable_at_rest_and_inconsistent_after_driving():
    # Ring 0 (0.1-0.3 m) reaches beyond the 0.51 x 0.43 m footprint except near its
    # corners (at -40 and +40 deg, 0.33 m out): sectors 3 and 6 (-48..-24, 24..48 deg)
    # leave no room for a pillar, the others can be lit while the robot stands still.
    schema = load_schema("crowdnav")
    for col in range(schema.grid.cols):
        w = np.zeros(schema.n_features, np.float32)
        w[0], w[2] = 2.0, schema.action_index("stop")
        for k in range(3):
            w[schema.grid.index(k, 0, col)] = 1
        r = realise(w, schema=schema)
        if col in (3, 6):
            assert "lies inside the robot's footprint" in r.reason, col
        else:
            assert r.realisable, (col, r.reason)
    w[2] = schema.action_index("forward")
    w[[schema.grid.index(k, 0, col) for k in range(3)]] = 0
    for k in range(3):
        w[schema.grid.index(k, 0, 4)] = 1
    reason = realise(w, schema=schema).reason
    assert reason.startswith(
        "frames inconsistent with the motion: every obstacle in occ[t][r0][c4]"
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_real_observations_are_realised_cell_for_cell(seed):
    # Observations the env really produced (static world, no pedestrians) are realisable,
    # and the rebuilt scene gives the same observation.
    tree = TreePolicy.load(HANDBUILT)
    env = CrowdNavEnv(scenario="stage3", action_set=10)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for a in rng.choice([0, 1, 2, 4, 5], size=6):
        obs, *_ = env.step(int(a))
    env.close()
    out = replay(tree, obs, "stop", steps=3, backend="fast")
    assert out["realisable"], out["reason"]
    assert out["observation_equal"], out["mismatch"]


def test_both_backends_agree_on_a_replayed_scene(reports):
    from xain_verify.verify import load_report

    tree = TreePolicy.load(HANDBUILT)
    v = load_report(reports["rest"]).trees[0].results[0].violations[0]
    runs = [replay(tree, v.witness, v.action, steps=20, backend=b) for b in ("fast", "pybullet")]
    assert runs[0]["consequence"] == runs[1]["consequence"]
    np.testing.assert_array_equal(runs[0]["trajectory"].poses, runs[1]["trajectory"].poses)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--index", "5"], "out of range"),
        (["--spec", "blocking"], "no witness of spec 'blocking'"),
        (["--steps", "0"], "--steps: must be at least 1"),
        (["--all", "--plot", "x.png"], "--plot needs a single witness"),
    ],
)
def test_bad_input_exits_2(reports, extra, message):
    root = ["--root", AT_REST.parent]
    code, _, err = run_cli("replay", HANDBUILT, "--report", reports["rest"], *root, *extra)
    assert code == 2 and message in err and "Traceback" not in err


def test_a_spec_file_outside_the_roots_is_refused(reports):
    code, _, err = run_cli("replay", HANDBUILT, "--report", reports["rest"])
    assert code == 2 and "freezing-at-rest.toml" in err and "--root" in err
    assert err.count("\n") == 1


def test_a_report_of_another_tree_exits_2(reports):
    other = REPO / "trees/examples/handbuilt_repaired.json"
    code, _, err = run_cli("replay", other, "--report", reports["rest"])
    assert code == 2 and "no results for this tree" in err
    code, _, err = run_cli("replay", HANDBUILT, "--report", REPO / "README.md")
    assert code == 2 and "Traceback" not in err


NEAR_GOAL = """
name = "near-goal-forward"
description = "Driving forward close to the goal, straight at it."
source = "a test of replay"
schemas = ["crowdnav"]
condition = "goal_dist < 1 and goal_bearing < 0.1 and goal_bearing > -0.1"
forbidden = "tagged(forward)"
assume = "goal_dist > 0.3"
"""


def test_reaching_the_goal_is_not_reproduction(tmp_path):
    # Issue 23.8: the witness is realised exactly and the tree drives forward as reported,
    # but the step reaches the goal: the episode ends as a success, nothing is reproduced.
    (tmp_path / "near.toml").write_text(NEAR_GOAL)
    tree = TreePolicy(schema="crowdnav", left=[1, -1, -1], right=[2, -1, -1],
                      feature=[0, -1, -1], threshold=[1.5, 0, 0], action=[-1, 2, 2])  # fmt: skip
    tree.save(tmp_path / "fwd.json")
    report = tmp_path / "r.json"
    code, _, err = run_cli(
        "check", tmp_path / "fwd.json", "--spec", tmp_path / "near.toml", "--format", "json",
        "-o", report,
    )  # fmt: skip
    assert code == 1, err
    args = ["replay", tmp_path / "fwd.json", "--report", report, "--spec", "near-goal-forward"]
    code, out, err = run_cli(*args, "--backend", "fast")
    assert "the tree picks forward, as reported" in out, out + err
    # Within 1 m, heading at the goal: any witness of the leaf drives onto the goal.
    assert code == 1 and "not reproduced: the robot reaches the goal" in out
    code, out, _ = run_cli(*args, "--backend", "fast", "--all")
    assert code == 1 and "realisable and reproduced: 0 of 1 witnesses" in out
