"""Extraction: VIPER weights and resampling, the VIPER/M-VIPER/DAgger loop, the
train-then-extract path on the quick profile, and the shipped artifacts."""

import json
from pathlib import Path

import numpy as np
import pytest
from support import REPO, run_cli

from xain_verify.extract import extract, resample
from xain_verify.extract._viper import viper_weights
from xain_verify.model import TreePolicy
from xain_verify.sim.metrics import summarize
from xain_verify.sim.rollout import run_episodes
from xain_verify.train import load_expert, stage_env_factory

SHIPPED = REPO / "trees" / "crowdnav"


def test_viper_weight_is_the_log_probability_gap():
    logp = np.log(np.array([[0.7, 0.2, 0.1], [1 / 3, 1 / 3, 1 / 3], [0.98, 0.01, 0.01]]))
    w = viper_weights(logp)
    np.testing.assert_allclose(w, [np.log(7.0), 0.0, np.log(98.0)], atol=1e-12)
    with pytest.raises(ValueError, match="shape"):
        viper_weights(np.zeros(3))


def test_resample_is_proportional_to_weight():
    rng = np.random.default_rng(0)
    idx = resample(np.array([0.0, 1.0, 3.0]), 40_000, rng=rng)
    counts = np.bincount(idx, minlength=3)
    assert counts[0] == 0  # a state where every action is as good is never drawn
    assert counts[2] / counts[1] == pytest.approx(3.0, rel=0.05)
    # An indifferent expert everywhere: uniform, not a division by zero.
    counts = np.bincount(resample(np.zeros(4), 40_000, rng=rng), minlength=4)
    assert counts.min() > 9_000


class _CartPoleExpert:
    """A known-good CartPole controller with soft log-probabilities.

    Push right when ``theta + 0.5 * theta_dot + 0.1 * x_dot`` is positive.
    The margin sets the confidence, so VIPER weights follow the margin.
    """

    def _score(self, obs):
        obs = np.atleast_2d(obs)
        return 8.0 * (obs[:, 2] + 0.5 * obs[:, 3] + 0.1 * obs[:, 1])

    def log_probs(self, obs):
        z = self._score(obs)
        return np.stack([-np.logaddexp(0, z), -np.logaddexp(0, -z)], axis=1)

    def predict(self, obs):
        return (self._score(obs) > 0).astype(np.int64)


def _cartpole():
    import gymnasium

    return gymnasium.make("CartPole-v1")


@pytest.mark.parametrize("method", ["viper", "dagger"])
def test_extraction_recovers_a_cartpole_controller(method, capsys):
    from tqdm import tqdm

    result = extract(
        _CartPoleExpert(),
        [_cartpole],
        method=method,
        iterations=3,
        episodes=4,
        eval_episodes=5,
        max_samples=8_000,
        max_depth=6,
        seed=0,
        progress=True,
        log=lambda line: tqdm.write(line),
    )
    # A progress bar on stderr (three steps per round); log lines through it.
    err = capsys.readouterr()
    assert f"{method} round 3/3" in err.err and "9/9" in err.err
    assert err.out.count(f"{method} round") == 3
    best = result.best_evaluation
    assert best["eval_mean_return"] >= 475  # the time limit is 500
    assert result.tree.get_depth() <= 6
    its = result.iterations
    assert [r["iteration"] for r in its] == [1, 2, 3]
    assert its[0]["rollout_policy"] == "expert" and its[1]["rollout_policy"] == "tree"
    # The aggregate grows every round; VIPER fits a fixed-size resample, DAgger all of it.
    sizes = [r["dataset_size"] for r in its]
    assert sizes == sorted(sizes) and sizes[-1] == result.data["states_total"]
    fitted = [r["samples_fitted"] for r in its]
    assert fitted == ([8_000] * 3 if method == "viper" else sizes)
    assert result.parameters["weights"] == (
        "uniform" if method == "dagger" else "max_a log pi - min_a log pi"
    )
    assert best == max(its, key=lambda r: (r["eval_mean_return"], -r["nodes"]))


def test_extract_rejects_two_size_limits_and_unknown_method():
    from xain_verify.exceptions import InputError

    with pytest.raises(InputError, match="not both"):
        extract(_CartPoleExpert(), [_cartpole], max_leaves=8, max_depth=3)
    with pytest.raises(InputError, match="unknown method"):
        extract(_CartPoleExpert(), [_cartpole], method="bc")


# ---------------------------------------------------------------- crowdnav, end to end


def _mean_return(policy, scenario, *, n, seed, action_set=6):
    env = {"id": "xain/CrowdNav-v0", "import": "xain_verify.sim"}
    env["kwargs"] = {"backend": "fast", "action_set": action_set}
    make = stage_env_factory(env, scenario)
    return summarize(run_episodes(policy, make, n_episodes=n, seed=seed))


@pytest.mark.slow  # a real training run: its quick profile trains for 1 minute of wall time
def test_quick_train_then_extract_learns_and_writes_a_faithful_tree(tmp_path):
    """The CI smoke test of the whole stage 1 + stage 2 path (quick profiles)."""
    expert_path = tmp_path / "expert.zip"
    code, out, err = run_cli(
        "train",
        "--quick",
        "--no-progress",
        "--checkpoint-dir",
        tmp_path / "ck",
        "-o",
        expert_path,
        cwd=tmp_path,
    )
    assert code == 0, err
    assert "wrote" in out
    expert = load_expert(expert_path)
    assert expert.schema == "crowdnav" and expert.env["stages"] == ["stage1"]

    # Learning happened: the deterministic expert beats a random policy on the same seeds.
    rng = np.random.default_rng(0)
    random = _mean_return(lambda o: rng.integers(0, 6, len(o)), "stage1", n=20, seed=99)
    trained = _mean_return(expert.predict, "stage1", n=20, seed=99)
    assert trained["mean_return"] > random["mean_return"] + 10, (trained, random)

    tree_path = tmp_path / "tree.json"
    code, out, err = run_cli(
        "extract", expert_path, "--method", "mviper", "--quick", "--max-leaves", "64",
        "-o", tree_path, "--log", tmp_path / "extract.log",
    )  # fmt: skip
    assert code == 0, err
    tree = TreePolicy.load(tree_path)
    assert tree.n_leaves <= 64
    prov = tree.provenance
    assert prov["method"] == "mviper" and prov["expert"]["sha256"] == expert.sha256
    assert prov["parameters"]["iterations"] == 2 and len(prov["iterations"]) == 2
    assert prov["data"]["states_total"] == prov["iterations"][-1]["dataset_size"]
    assert "round 2" in (tmp_path / "extract.log").read_text()
    # The tree imitates the expert on the states it visits itself (well above chance 1/6).
    best = prov["iterations"][prov["best_iteration"] - 1]
    assert best["eval_agreement"] > 0.5


def test_extract_bad_expert_file_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"PK\x03\x04 not really")
    code, out, err = run_cli("extract", bad, "-o", tmp_path / "t.json")
    assert code == 2 and out == ""
    assert str(bad) in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "t.json").exists()


def test_extract_bad_stage_fails_before_any_work(tmp_path):
    for flag in ("--stage", "--report-on"):
        code, _, err = run_cli(
            "extract", SHIPPED / "expert.zip", flag, "nosuch", "-o", tmp_path / "t.json"
        )
        assert code == 2 and "unknown scenario 'nosuch'" in err
        assert "round" not in err and not (tmp_path / "t.json").exists()


def test_extraction_is_deterministic(tmp_path):
    trees = []
    for k in range(2):
        out = tmp_path / f"t{k}.json"
        code, _, err = run_cli(
            "extract", SHIPPED / "expert.zip", "--method", "viper", "--quick",
            "--max-leaves", "32", "-o", out,
        )  # fmt: skip
        assert code == 0, err
        trees.append(TreePolicy.load(out))
    a, b = trees
    for key in ("left", "right", "feature", "threshold", "action"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert a.provenance["stages"] == ["stage5"]  # viper: the final stage only


# ---------------------------------------------------------------- shipped artifacts


def test_shipped_expert_and_tree_load_and_evaluate():
    expert = load_expert(SHIPPED / "expert.zip")
    tree = TreePolicy.load(SHIPPED / "mviper.json")
    assert tree.schema.name == expert.schema == "crowdnav"
    assert tree.node_count <= 2000
    assert tree.provenance["method"] == "mviper"
    assert tree.provenance["expert"]["sha256"] == expert.sha256
    stage = expert.env["stages"][0]
    for policy in (expert.predict, tree.predict):
        res = _mean_return(policy, stage, n=10, seed=2024)
        assert res["success_rate"] >= 0.7, res
    log = (SHIPPED / "mviper.log").read_text()
    assert "wrote" in log
    readme = (SHIPPED / "README.md").read_text()
    assert "xain-verify train" in readme and "xain-verify extract" in readme


def test_shipped_expert_through_eval_command(tmp_path):
    code, _, err = run_cli(
        "eval", SHIPPED / "mviper.json", "--scenario", "stage1", "--episodes", "4", "--seed", "1",
        "--json", tmp_path / "m.json",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(Path(tmp_path / "m.json").read_text())


def test_ctrl_c_stops_extract_quickly_and_leaves_no_output(tmp_path):
    """SIGINT mid-extraction: exit 130 long before the work would end, no tree, no temp file.

    The latency itself (1 s is the target) is not asserted: wall-clock time on a shared
    machine says nothing; the 30 s bound only tells "stopped" from "ran to the end".
    """
    import signal
    import subprocess
    import sys
    import time

    out, log = tmp_path / "t.json", tmp_path / "x.log"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "xain_verify",
            "extract",
            SHIPPED / "expert.zip",
            "--quick",
            "--no-progress",
            "--log",
            log,
            "-o",
            out,
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = proc.stderr.readline()  # the work has started: outputs checked, envs built
        assert first.startswith("extract mviper from"), first
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    finally:
        proc.kill()
    rest = proc.stderr.read()
    assert code == 130, rest
    assert "interrupted" in rest and "Traceback" not in rest
    assert not out.exists()
    # Issue 23.6: an interrupted command leaves nothing, its log included.
    assert list(tmp_path.iterdir()) == []
