"""K-step specs (``check --horizon K``): the motion model against the lidar, the unrolled
query's verdicts and witnesses, a K-step witness replayed in the simulator, bad input."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from support import REPO, cli

from xain_verify import TreePolicy
from xain_verify.exceptions import InputError
from xain_verify.verify import _horizon as H
from xain_verify.verify import check_horizon, load_horizon_spec

HANDBUILT = REPO / "trees" / "examples" / "handbuilt.json"
SPIN = REPO / "specs" / "horizon" / "spin-back.toml"


def _pose_after(th, v, w, dt=0.1):
    if w == 0:
        return v * dt * math.cos(th), v * dt * math.sin(th), th
    t1 = th + w * dt
    return v / w * (math.sin(t1) - math.sin(th)), -v / w * (math.cos(t1) - math.cos(th)), t1


def test_motion_model_contains_every_lidar_transition():
    """Soundness of the next-frame bound: in random still worlds (pillars 2-40 cm, boxes
    at any angle), after every action, each lit cell the model bounds has a lit support
    cell in the frame before (the fast backend's ray caster)."""
    from xain_verify.model import load_schema
    from xain_verify.sim.scene import GridFolder, cast_rays

    schema = load_schema("crowdnav")
    fold, motions = GridFolder(schema.grid), H._motions(schema)
    rng = np.random.default_rng(2112)
    pairs = lit = 0
    for _ in range(120):
        k, nb = rng.integers(3, 25), rng.integers(0, 6)
        circles = np.column_stack(
            [rng.uniform(-4.5, 4.5, k), rng.uniform(-4.5, 4.5, k), rng.uniform(0.02, 0.4, k)]
        )
        boxes = np.column_stack(
            [
                rng.uniform(-4.5, 4.5, (nb, 2)),
                rng.uniform(0.05, 1.5, (nb, 2)),
                rng.uniform(-np.pi, np.pi, nb),
            ]
        )
        th = rng.uniform(-np.pi, np.pi)
        r0 = cast_rays(np.array([0.0, 0.0, th]), boxes, circles)
        if r0.min() < 0.3:  # the robot would touch something
            continue
        f0 = fold(r0) > 0.5
        for a, act in enumerate(schema.actions):
            r1 = cast_rays(np.array(_pose_after(th, act.v, act.w)), boxes, circles)
            if r1.min() < 0.3:
                continue
            f1 = fold(r1) > 0.5
            pairs += 1
            for c, sup in enumerate(motions[a].support):
                if sup is not None and f1[c]:
                    lit += 1
                    assert f0[list(sup)].any(), (act.name, c)
    assert pairs > 500 and lit > 2000  # the test saw real transitions


def test_turn_on_the_spot_bounds_most_cells():
    """The model is informative for turns: every cell but the entering sectors and the
    last ring is bounded by a handful of cells."""
    from xain_verify.model import load_schema

    schema = load_schema("crowdnav")
    m = H._motions(schema)[schema.action_index("rotate-left")]
    bounded = [s for s in m.support if s is not None]
    assert len(bounded) == 54 and max(map(len, bounded)) <= 9
    # column 9 (the leftmost sector) enters the view on a left turn: unknown
    assert all(m.support[r * 10 + 9] is None for r in range(7))


def test_handbuilt_violates_and_every_trace_replays():
    tree = TreePolicy.load(HANDBUILT)
    report = check_horizon(tree, "spin-back", steps=4, max_traces=3, paths=[str(HANDBUILT)])
    [(_, _, [result])] = report.trees
    assert report.exit_code == 1 and result.verdict == "violated" and result.traces
    spec = load_horizon_spec("spin-back")
    b = H._Bound(spec, tree.schema)
    from xain_verify.verify import lang

    for trace in result.traces:
        X = trace.states
        assert X.dtype == np.float32 and X.shape == (4, tree.schema.n_features)
        names = [tree.schema.action_names[a] for a in tree.predict(X)]
        assert tuple(names) == trace.actions
        assert lang.evaluate(b.start, X[0])
        turn = sum(tree.schema.actions[tree.schema.action_index(a)].w * 0.1 for a in names)
        assert abs(turn) <= math.radians(5)
        # prev_action follows the trace, the frames shift
        assert [int(x) for x in X[1:, 2]] == [tree.schema.action_index(a) for a in names[:-1]]
        assert np.array_equal(X[1:, 73:143], X[:-1, 3:73])
    assert len({t.actions for t in result.traces}) == len(result.traces)  # distinct sequences


def test_k_step_witness_replays_in_the_simulator(tmp_path):
    """The must-show: a K-step witness realised as a scene, and the tree in the simulator
    takes the witness's K actions, turning back to its start heading."""
    from xain_verify.simtest import replay

    # A bang-bang heading controller whose turn (0.1 rad) is larger than its dead band:
    # it overshoots the goal direction and turns back, every step.
    tree = TreePolicy(
        schema="crowdnav",
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[1, -1, -1],
        threshold=[0.0, 0.0, 0.0],
        action=[-1, 5, 1],  # goal_bearing <= 0: rotate-right, else rotate-left
    )
    # The goal well beyond the env's 0.3 m tolerance: a witness at goal_dist 0.3000001
    # would end the episode at the first step (the env's distance is float64).
    spec = tmp_path / "spin-back.toml"
    spec.write_text(
        SPIN.read_text().replace('assume = "goal_dist > 0.3"', 'assume = "goal_dist > 1"')
    )
    report = check_horizon(tree, str(spec), steps=4, max_traces=1)
    trace = report.trees[0][2][0].traces[0]
    assert trace.preference.startswith("stood still before")
    out = replay(tree, trace.states[0], trace.actions[0], steps=4, backend="fast")
    assert out["realisable"] and out["observation_equal"], out["reason"]
    traj = out["trajectory"]
    taken = tuple(tree.schema.action_names[a] for a in traj.actions[:4])
    assert taken == trace.actions
    heading = np.unwrap(traj.poses[:5, 2])
    assert abs(heading[4] - heading[0]) <= math.radians(5)


def test_always_turning_left_is_certified_and_slow_turns_are_not():
    always = TreePolicy(
        schema="crowdnav", left=[-1], right=[-1], feature=[0], threshold=[0.0], action=[1]
    )
    assert check_horizon(always, "spin-back", steps=4).verdict == "certified"
    # one slow turn (0.05 rad, 2.9 degrees) is within 5 degrees of the start: K = 1 violates
    slow = TreePolicy(
        schema="crowdnav", left=[-1], right=[-1], feature=[0], threshold=[0.0], action=[7]
    )
    r = check_horizon(slow, "spin-back", steps=1)
    assert r.verdict == "violated" and r.trees[0][2][0].traces[0].actions == ("slow-rotate-left",)
    # and a full turn (63 steps of 0.1 rad = 6.3 rad) comes back within 5 degrees
    assert check_horizon(always, "spin-back", steps=16).verdict == "certified"


def test_one_step_and_k_step_specs_are_not_mixed(tmp_path):
    from xain_verify.verify import check

    tree = TreePolicy.load(HANDBUILT)
    with pytest.raises(InputError, match="K-step spec"):
        check(tree, str(SPIN))
    with pytest.raises(InputError, match="no \\[horizon\\] table"):
        check_horizon(tree, str(REPO / "specs" / "freezing.toml"), steps=2)


@pytest.mark.parametrize("k", ["0", "-1", "1.5", "inf", "nan", "17"])
def test_bad_horizon_exit_2_nothing_written(capsys, tmp_path, k):
    out = tmp_path / "r.json"
    code, _, err = cli(capsys, "check", HANDBUILT, "--horizon", k, "-o", out)
    assert code == 2 and "--horizon" in err and not out.exists()
    assert len(err.strip().splitlines()[-1]) > 0 and "Traceback" not in err


def test_frame_the_schema_lacks_is_located(capsys, tmp_path):
    spec = tmp_path / "past.toml"
    text = SPIN.read_text().replace("net_turn_max_deg = 5", 'during = "none(occ[t-3][0][0])"')
    spec.write_text(text)
    out = tmp_path / "r.txt"
    code, _, err = cli(capsys, "check", HANDBUILT, "--horizon", "2", "--spec", spec, "-o", out)
    assert code == 2 and not out.exists()
    line = err.strip().splitlines()[-1]
    assert re.search(r"past\.toml:\d+:\d+", line) and "t-3" in line, line


def test_schema_without_robot_exit_2(capsys, tmp_path):
    from xain_verify.model import load_schema

    text = (REPO / "xain_verify" / "model" / "schemas" / "crowdnav.toml").read_text()
    start = text.index("[robot]")
    end = text.index("[grid]")
    schema = tmp_path / "crowdnav.toml"
    schema.write_text(text[:start] + text[end:])
    assert load_schema(schema).robot is None
    out = tmp_path / "r.txt"
    code, _, err = cli(
        capsys, "check", HANDBUILT, "-s", schema, "--horizon", "2", "--spec", SPIN, "-o", out
    )
    assert code == 2 and "[robot]" in err and not out.exists()


def test_one_step_only_options_refused(capsys, tmp_path):
    cert = tmp_path / "c.json"
    code, _, err = cli(capsys, "check", HANDBUILT, "--horizon", "2", "--certificate", cert)
    assert code == 2 and "--certificate" in err and not cert.exists()


def test_cli_json_report(capsys, tmp_path):
    import json

    out = tmp_path / "r.json"
    code, _, err = cli(
        capsys, "check", HANDBUILT, "--horizon", "2", "--first", "--format", "json", "-o", out
    )
    assert code == 1, err
    doc = json.loads(out.read_text())
    assert doc["format"] == "xain-horizon-report" and doc["exit_code"] == 1
    [spec] = doc["trees"][0]["specs"]
    assert spec["verdict"] == "violated" and len(spec["traces"]) == 1
    assert len(spec["traces"][0]["steps"]) == 2


def test_bad_horizon_table(tmp_path):
    spec = tmp_path / "x.toml"
    spec.write_text(SPIN.read_text().replace("net_turn_max_deg = 5", "net_turn_max_deg = 400"))
    with pytest.raises(InputError, match=r"0\.\.180"):
        load_horizon_spec(spec)
    spec.write_text(SPIN.read_text().replace("net_turn_max_deg = 5", "steps = 4"))
    with pytest.raises(InputError, match="unknown key 'steps'"):
        load_horizon_spec(spec)
