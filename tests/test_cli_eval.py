"""``xain-verify eval``: the Table-I table, JSON, plots, and the policy kinds."""

import json
import sys

import numpy as np
import pytest

from xain_verify import TreePolicy
from xain_verify.cli import main
from xain_verify.sim.evaluate import Policy, load_policy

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
        ]
    )
    text = capsys.readouterr().out
    assert code == 0
    for column in (
        "reward/step",
        "crash",
        "freeze",
        "freezing (public)",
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
    monkeypatch.setitem(sys.modules, "xain_verify.train", None)  # import fails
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
        assert a.steps == b.steps and np.abs(a.poses - b.poses).max() < 1e-6
    for key in ("crash_pct", "success_pct", "oscillation_pct", "freeze_pct"):
        assert fast.summary[key] == ref.summary[key]
