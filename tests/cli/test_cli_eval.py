"""``xain-verify eval``: the Table-I table, JSON, plots, and the policy kinds."""

import json
import sys

import numpy as np
import pytest
from support import BASE_SCENARIO as BASE

from xain_verify import TreePolicy
from xain_verify._io import file_sha256
from xain_verify.cli import main
from xain_verify.sim.evaluate import Policy
from xain_verify.train import load_policy

PNG = b"\x89PNG\r\n\x1a\n"


def test_eval_baseline_on_heldout_plus(tmp_path, capsys):
    plots, out = tmp_path / "plots", tmp_path / "eval.json"
    code = main(
        [
            "eval",
            "baseline",
            "--scenario",
            "heldout_plus",
            "--episodes",
            "2",
            "--seed",
            "0",
            "--plot",
            str(plots),
            "--json",
            str(out),
            "--wide",
        ]
    )
    text = capsys.readouterr().out
    assert code == 0
    for column in (
        "reward/step",
        "crash",
        "still 2 s",
        "timeouts (paper's freezing)",
        "stuck",
        "reversals/min",
        "oscillation",
        "osc. length (m)",
        "path (m)",
        "success",
        "time to goal (s)",
    ):
        assert column in text
    assert "heldout_plus (held out)" in text
    png = plots / "heldout_plus_baseline.png"
    assert png.read_bytes()[:8] == PNG and png.stat().st_size > 10_000
    doc = json.loads(out.read_text())
    assert doc["scenario"] == "heldout_plus" and doc["heldout"] is True
    (result,) = doc["results"]
    assert result["policy"] == "baseline"
    assert [e["seed"] for e in result["episodes"]] == [0, 1]
    s = result["summary"]
    assert s["episodes"] == 2
    assert s["crash_pct"] + s["success_pct"] + s["timeout_pct"] == pytest.approx(100)
    # The table shows the JSON's numbers.
    assert f"{s['reward_per_step']:.3f}" in text


def _tiny_tree(path):
    # bearing <= -0.2: forward-right; bearing <= 0.2: forward; else forward-left.
    tree = TreePolicy(
        schema="crowdnav",
        left=[1, -1, 3, -1, -1],
        right=[2, -1, 4, -1, -1],
        feature=[1, 0, 1, 0, 0],
        threshold=[-0.2, 0, 0.2, 0, 0],
        action=[0, 4, 0, 2, 0],
    )
    tree.save(path)
    return tree


def test_eval_tree_is_deterministic(tmp_path, capsys):
    path = tmp_path / "tree.json"
    _tiny_tree(path)
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}.json"
        assert (
            main(
                [
                    "eval",
                    str(path),
                    "--scenario",
                    "stage1",
                    "--episodes",
                    "3",
                    "--seed",
                    "5",
                    "--json",
                    str(out),
                ]
            )
            == 0
        )
        runs.append(json.loads(out.read_text()))
    capsys.readouterr()
    assert runs[0] == runs[1]
    # Steering at the goal gets there in an empty field.
    assert runs[0]["results"][0]["summary"]["success_pct"] > 0


def test_eval_several_policies_share_the_episodes(tmp_path, capsys):
    path = tmp_path / "tree.json"
    _tiny_tree(path)
    out = tmp_path / "both.json"
    args = ["eval", "baseline", str(path), "--scenario", "stage2", "--episodes", "2"]
    assert main([*args, "--json", str(out), "--plot", str(tmp_path)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert any(line.startswith("baseline ") for line in table)
    assert any(line.startswith("tree.json ") for line in table)
    doc = json.loads(out.read_text())
    assert [r["policy"] for r in doc["results"]] == ["baseline", str(path)]
    seeds = [[e["seed"] for e in r["episodes"]] for r in doc["results"]]
    assert seeds[0] == seeds[1] == [0, 1]
    assert (tmp_path / "stage2_tree.json.png").is_file()


def test_eval_pybullet_backend_agrees_with_fast(tmp_path, capsys):
    docs = {}
    for backend in ("fast", "pybullet"):
        out = tmp_path / f"{backend}.json"
        assert (
            main(
                [
                    "eval",
                    "baseline",
                    "--scenario",
                    "stage2",
                    "--episodes",
                    "2",
                    "--backend",
                    backend,
                    "--json",
                    str(out),
                ]
            )
            == 0
        )
        docs[backend] = json.loads(out.read_text())["results"][0]
    capsys.readouterr()
    assert [e["event"] for e in docs["fast"]["episodes"]] == [
        e["event"] for e in docs["pybullet"]["episodes"]
    ]


def test_all_policy_kinds_share_the_protocol(tmp_path):
    path = tmp_path / "tree.json"
    tree = _tiny_tree(path)
    obs = np.zeros((4, 213), np.float32)
    obs[:, 1] = [-1.0, 0.0, 1.0, 0.1]
    from xain_verify.sim import CrowdNavEnv

    for policy in (load_policy("baseline", env=CrowdNavEnv), load_policy(path)):
        assert isinstance(policy, Policy)
        actions = policy.predict(obs)
        assert actions.shape == (4,) and actions.dtype.kind == "i"
    assert load_policy(path).predict(obs).tolist() == tree.predict(obs).tolist() == [4, 2, 0, 2]


def test_expert_without_train_extra(tmp_path, monkeypatch, capsys):
    expert = tmp_path / "expert.zip"
    expert.write_bytes(b"PK\x05\x06" + b"\0" * 18)
    monkeypatch.setitem(sys.modules, "torch", None)  # import fails
    code = main(["eval", str(expert), "--scenario", "stage1", "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "train extra" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["eval", "missing.json", "--scenario", "stage1"], "no such policy file"),
        (["eval", "baseline", "--scenario", "nowhere"], "unknown scenario 'nowhere'"),
    ],
)
def test_eval_bad_input(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_eval_unknown_policy_type(tmp_path, capsys):
    path = tmp_path / "policy.pt"
    path.write_bytes(b"x")
    assert main(["eval", str(path), "--scenario", "stage1"]) == 2
    assert "unknown policy file type '.pt'" in capsys.readouterr().err


@pytest.mark.slow
def test_heldout_evaluation_is_the_same_on_both_backends():
    """The closing-note evaluation (20 episodes), pybullet against fast: same outcomes."""
    from xain_verify.sim import CrowdNavEnv
    from xain_verify.sim.evaluate import evaluate

    runs = {
        b: evaluate(CrowdNavEnv.baseline(), scenario="heldout_plus", episodes=20, seed=0, backend=b)
        for b in ("fast", "pybullet")
    }
    fast, ref = runs["fast"], runs["pybullet"]
    assert [t.event for t in fast.trajectories] == [t.event for t in ref.trajectories]
    for a, b in zip(fast.trajectories, ref.trajectories, strict=True):
        assert a.length == b.length and np.abs(a.poses - b.poses).max() < 1e-6
    for key in ("crash_pct", "success_pct", "oscillation_pct", "freeze_pct"):
        assert fast.summary[key] == ref.summary[key]


def test_eval_suite_heldout_gives_a_row_per_world_and_policy_and_a_pooled_row(tmp_path, capsys):
    from xain_verify.sim._scenario import suite

    worlds = [s.name for s in suite("heldout")]
    assert worlds == [
        "heldout/aisles",
        "heldout/crowd",
        "heldout/doorway",
        "heldout/utrap",
        "heldout_plus",
    ]
    tree = tmp_path / "tree.json"
    _tiny_tree(tree)
    out = tmp_path / "suite.json"
    argv = ["eval", "baseline", str(tree), "--suite", "heldout", "--episodes", "1"]
    assert main([*argv, "--seed", "10000", "--json", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    # The terminal table fits 100 columns: a line per world, its policies indented below.
    assert max(len(line) for line in lines) <= 100
    for world in [*worlds, "pooled"]:
        k = lines.index(f"{world}:")
        assert lines[k + 1].startswith("  baseline ") and lines[k + 2].startswith("  tree.json ")
    k = lines.index("pooled:")
    pooled = lines[k + 1 : k + 3]
    assert len(pooled) == 2 and all(" 5 " in line for line in pooled)
    # Every rate is printed with its interval.
    assert all("% [" in line for line in pooled)
    doc = json.loads(out.read_text())
    assert doc["suite"] == "heldout" and doc["scenarios"] == worlds
    assert [(r["scenario"], r["policy"]) for r in doc["results"]] == [
        (w, p) for w in worlds for p in ("baseline", str(tree))
    ]
    (b, t) = doc["pooled"]
    assert b["summary"]["episodes"] == t["summary"]["episodes"] == 5
    per_world = [r["summary"]["success_pct"] for r in doc["results"] if r["policy"] == "baseline"]
    assert b["summary"]["success_pct"] == pytest.approx(sum(per_world) / 5)
    lo, hi = b["summary"]["success_pct_ci"]
    assert lo <= b["summary"]["success_pct"] <= hi


def test_table_writes_markdown_json_and_figures(tmp_path, capsys):
    tree = tmp_path / "tree.json"
    _tiny_tree(tree)
    out = tmp_path / "table"
    argv = ["table", "--expert", str(tree), "--mviper", str(tree)]
    assert main([*argv, "--oscillation-fix", str(tree), "--episodes", "1", "-o", str(out)]) == 0
    capsys.readouterr()
    md = (out / "table.md").read_text()
    for heading in (
        "## Table I (pooled over the suite)",
        "## Table II: timeouts and standing still",
    ):
        assert heading in md
    for column in (
        "reward/step",
        "% crash",
        "% timeouts (the paper's freezing count)",
        "oscillation %",
        "avg osc. length (m)",
        "path length (m)",
        "% stuck",
        "% success",
        "% standing still 2 s",
    ):
        assert column in md
    assert "| Expert (PPO) | 5 |" in md and "| M-VIPER + oscillation fix | 5 |" in md
    assert "seeds 10000..10000" in md and "xain-verify table --suite heldout" in md
    doc = json.loads((out / "table.json").read_text())
    assert [r["policy"] for r in doc["rows"]] == [
        "Expert (PPO)",
        "M-VIPER",
        "M-VIPER + oscillation fix",
    ]
    assert doc["seeds"] == [10000, 10000]
    # Each row names the bytes it measured.
    assert {r["file_sha256"] for r in doc["rows"]} == {file_sha256(tree)}
    # The same tree twice gives the same row.
    assert doc["rows"][1]["pooled"] == doc["rows"][2]["pooled"]
    for world in (
        "heldout_aisles",
        "heldout_crowd",
        "heldout_doorway",
        "heldout_utrap",
        "heldout_plus",
    ):
        assert (out / "figures" / f"{world}.png").read_bytes()[:8] == PNG


def _one_line_exit_2(argv, capsys, *inputs):
    """Run argv; assert exit 2, one error line, no traceback, inputs unchanged."""
    before = [p.read_bytes() for p in inputs]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert [p.read_bytes() for p in inputs] == before
    return err


EVAL = ["eval", "baseline", "--scenario", "stage1"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--episodes", "0"], "--episodes: must be at least 1"),
        (["--episodes", "-3"], "--episodes: must be at least 1"),
        (["--episodes", "nan"], "--episodes: expected an integer"),
        (["--episodes", "inf"], "--episodes: expected an integer"),
        (["--episodes", "2.5"], "--episodes: expected an integer"),
        (["--episodes", "10001"], "--episodes: must be at most 10,000"),
        (["--seed", "-1"], "--seed: must be at least 0"),
        (["--seed", "nan"], "--seed: expected an integer"),
        (["--seed", "1e3"], "--seed: expected an integer"),
        (["--seed", str(2**63)], "--seed: must be at most"),
        (["--collision", "bumper"], "--collision: invalid choice"),
        (["--suite", "heldout"], "not allowed with argument --scenario"),
    ],
)
def test_eval_bad_numbers_exit_2_with_one_line(extra, message, capsys):
    assert message in _one_line_exit_2([*EVAL, *extra], capsys)


def test_eval_checks_outputs_before_the_work(tmp_path, capsys):
    import time

    tree = tmp_path / "tree.json"
    _tiny_tree(tree)
    a_file = tmp_path / "file.txt"
    a_file.write_text("keep")
    slow = ["eval", str(tree), "--scenario", "stage5", "--episodes", "10000"]
    cases = [
        (["--json", str(tmp_path / "nodir" / "x.json")], "the folder of --json does not exist"),
        (["--json", str(tmp_path)], "--json exists and is not a regular file"),
        (["--json", str(tree)], "--json would overwrite the input"),
        (["--plot", str(a_file)], "--plot exists and is not a folder"),
    ]
    for extra, message in cases:
        start = time.process_time()
        assert message in _one_line_exit_2([*slow, *extra], capsys, tree, a_file)
        assert time.process_time() - start < 5  # CPU s; 10000 episodes would take many minutes
    assert not (tmp_path / "nodir").exists()


SCENARIO = BASE  # a valid world; each case appends a bad table


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            "[[random_pedestrians]]\ncount = 100000\nspeed = 0.5\n",
            "random_pedestrians[0].count: 100000 random pedestrians is over the limit",
        ),
        (
            "[[random_obstacles]]\nkind = 'cylinder'\ncount = 10000000\nradius = 0.2\n",
            "random_obstacles[0].count: 10000000 random obstacles is over the limit",
        ),
        (
            "[[random_obstacles]]\nkind = 'box'\ncount = 150\nsize = 0.2\n"
            "[[random_obstacles]]\nkind = 'box'\ncount = 60\nsize = 0.2\n",
            "random_obstacles[1].count",
        ),
        (
            "[[pedestrians]]\nroute = [[1.0, 1.0]]\nspeed = 0.5\n"
            "[[random_pedestrians]]\ncount = 100\nspeed = 0.5\n",
            "random_pedestrians[0].count",
        ),
        (
            "[[random_pedestrians]]\ncount = 2\nspeed = 0.5\nwaypoints = 100000\n",
            "waypoints: 100000 waypoints is over the limit",
        ),
        (
            "[[obstacles]]\nkind = 'cylinder'\ncenter = [2.0, nan]\nradius = 0.2\n",
            "obstacles[0].center[1]: expected a finite number",
        ),
        (
            "[[obstacles]]\nkind = 'cylinder'\ncenter = [2.0, 2.0]\nradius = inf\n",
            "obstacles[0].radius: expected a finite number",
        ),
        (
            "[[obstacles]]\nkind = 'cylinder'\ncenter = [2.0, 2.0]\nradius = 1e999\n",
            "obstacles[0].radius: expected a finite number",
        ),
        (
            "[[obstacles]]\nkind = 'cylinder'\ncenter = [1e300, 2.0]\nradius = 0.2\n",
            "obstacles[0].center[0]: 1e+300 is out of range",
        ),
        ("[[pedestrians]]\nroute = [[1.0, 1.0]]\nspeed = -0.5\n", "speed: must be at least 0"),
    ],
)
def test_scenario_bad_values_exit_2_with_one_line(tmp_path, capsys, body, message):
    path = tmp_path / "bad.toml"
    path.write_text(SCENARIO + body)
    err = _one_line_exit_2(["eval", "baseline", "--scenario", str(path)], capsys, path)
    assert message in err and str(path) in err


def test_max_steps_is_capped(tmp_path, capsys):
    path = tmp_path / "long.toml"
    path.write_text("max_steps = 100000000\n" + SCENARIO)
    err = _one_line_exit_2(["eval", "baseline", "--scenario", str(path)], capsys, path)
    assert "max_steps: 100000000 steps is over the limit" in err


def test_table_checks_its_outputs_and_numbers_first(tmp_path, capsys):
    a_file = tmp_path / "file.txt"
    a_file.write_text("keep")
    err = _one_line_exit_2(["table", "--episodes", "1", "-o", str(a_file)], capsys, a_file)
    assert "-o exists and is not a folder" in err
    (tmp_path / "out" / "table.md").mkdir(parents=True)
    err = _one_line_exit_2(["table", "--episodes", "1", "-o", str(tmp_path / "out")], capsys)
    assert "table.md: -o exists and is not a regular file" in err
    err = _one_line_exit_2(["table", "--seed", "-5", "-o", str(tmp_path)], capsys)
    assert "--seed: must be at least 0" in err


def test_eval_collision_rule_reaches_the_env(tmp_path, capsys):
    body = tmp_path / "wall.toml"
    # Driving straight at a wall 0.74 m ahead: the footprint touches it at
    # step 5, the paper's lidar rule fires at step 6 (see test_sim_env).
    body.write_text(
        "[arena]\nsize = [10.0, 10.0]\nwalls = false\n[start]\nx = 0.0\ny = 0.0\nheading = 0\n"
        "[goal]\nx = 3.0\ny = 0.0\n[[obstacles]]\nkind = 'box'\ncenter = [1.24, 0.0]\n"
        "size = [1.0, 4.0]\n"
    )
    tree = tmp_path / "tree.json"
    _tiny_tree(tree)  # the goal is straight ahead: forward
    steps = {}
    for rule in ("footprint", "lidar"):
        out = tmp_path / f"{rule}.json"
        argv = ["eval", str(tree), "--scenario", str(body), "--episodes", "1"]
        assert main([*argv, "--collision", rule, "--json", str(out)]) == 0
        doc = json.loads(out.read_text())
        assert doc["collision"] == rule
        (episode,) = doc["results"][0]["episodes"]
        assert episode["event"] == "collision"
        steps[rule] = episode["steps"]
    capsys.readouterr()
    assert steps == {"footprint": 5, "lidar": 6}
