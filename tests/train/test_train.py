"""Training: configuration files, the safe expert file, PPO with checkpoints and resume.

The PPO runs here use gymnasium's CartPole (a task with a known answer) so that
they take seconds; the crowdnav path is in ``test_extract.py``.
"""

import json
import zipfile

import numpy as np
import pytest
from gymnasium import spaces

from xain_verify.exceptions import InputError
from xain_verify.sim.rollout import run_episodes
from xain_verify.train import load_config, load_expert, save_expert, train
from xain_verify.train._expert import policy_kwargs
from xain_verify.train._ppo import _is_new_best


def _policy(n_obs=5, n_actions=3, seed=0):
    import torch as th
    from stable_baselines3.common.policies import ActorCriticPolicy

    th.manual_seed(seed)
    low = np.array([0.0, -np.pi, 0.0] + [-np.inf] * (n_obs - 3), dtype=np.float32)
    high = np.array([20.0, np.pi, 9.0] + [np.inf] * (n_obs - 3), dtype=np.float32)
    return ActorCriticPolicy(
        spaces.Box(low, high, dtype=np.float32),
        spaces.Discrete(n_actions),
        lr_schedule=lambda _: 0.0,
        **policy_kwargs(net_arch=[16, 16], activation="tanh", scale_observations=True),
    )


META = {
    "architecture": {"net_arch": [16, 16], "activation": "tanh", "scale_observations": True},
    "env": {"id": "CartPole-v1"},
    "schema": None,
    "provenance": {"note": "test"},
}


def test_expert_file_round_trip_is_exact(tmp_path):
    policy = _policy()
    digest = save_expert(tmp_path / "e.zip", policy=policy, meta=META)
    expert = load_expert(tmp_path / "e.zip")
    assert expert.sha256 == digest
    X = np.random.default_rng(0).normal(size=(64, 5)).astype(np.float32) * 3
    import torch as th

    with th.no_grad():
        logits = policy.get_distribution(th.as_tensor(X)).distribution.logits.numpy()
    np.testing.assert_array_equal(expert.predict(X), logits.argmax(1))
    np.testing.assert_allclose(np.exp(expert.log_probs(X)).sum(1), 1.0, rtol=1e-6)
    assert expert.predict(X[0]).shape == (1,)
    assert expert.meta["provenance"] == {"note": "test"}
    assert expert.n_actions == 3
    # Unbounded observation sides survive as null, not as float32 max.
    doc = json.loads(zipfile.ZipFile(tmp_path / "e.zip").read("expert.json"))
    assert doc["observation"]["low"][3] is None and doc["observation"]["high"][:3] == [
        20.0,
        pytest.approx(np.pi),
        9.0,
    ]


def test_expert_weights_are_read_without_pickle(tmp_path, monkeypatch):
    """``load_expert`` must call torch.load with weights_only=True, never plain pickle."""
    import pickle

    import torch as th

    save_expert(tmp_path / "e.zip", policy=_policy(), meta=META)
    calls = []
    real = th.load

    def spy(*args, **kwargs):
        calls.append(kwargs.get("weights_only"))
        return real(*args, **kwargs)

    def no_pickle(*args, **kwargs):
        raise AssertionError("pickle.loads called")

    monkeypatch.setattr(th, "load", spy)
    monkeypatch.setattr(pickle, "loads", no_pickle)
    load_expert(tmp_path / "e.zip")
    assert calls == [True]


def test_sb3_model_zip_is_refused_unopened(tmp_path):
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, device="cpu")
    model.save(tmp_path / "sb3.zip")
    with pytest.raises(InputError, match=r"sb3\.zip.*pickle"):
        load_expert(tmp_path / "sb3.zip")


def _rewrite(src, dst, **members):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            zout.writestr(name, members.pop(name, zin.read(name)))
        for name, data in members.items():
            zout.writestr(name, data)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        ("garbage", "not a zip"),
        ("truncated", "not a zip"),
        ("bad_json", "expert.json:1:2: not valid JSON"),
        ("wrong_format", "not an xain-expert file"),
        ("wrong_arch", "weights do not load"),
        ("pickled_weights", "weights do not load"),
        ("missing", "cannot read"),
    ],
)
@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_malformed_expert_file_is_an_input_error_naming_it(tmp_path, mutate, message):
    good = tmp_path / "good.zip"
    save_expert(good, policy=_policy(), meta=META)
    bad = tmp_path / "bad.zip"
    meta = json.loads(zipfile.ZipFile(good).read("expert.json"))
    if mutate == "garbage":
        bad.write_bytes(b"\x00not a zip" * 10)
    elif mutate == "truncated":
        bad.write_bytes(good.read_bytes()[:200])
    elif mutate == "bad_json":
        _rewrite(good, bad, **{"expert.json": b"{nope"})
    elif mutate == "wrong_format":
        _rewrite(good, bad, **{"expert.json": json.dumps({**meta, "format": "x"})})
    elif mutate == "wrong_arch":
        meta["architecture"]["net_arch"] = [32]
        _rewrite(good, bad, **{"expert.json": json.dumps(meta)})
    elif mutate == "pickled_weights":
        import pickle

        _rewrite(good, bad, **{"policy.pt": pickle.dumps({"x": object()})})
    with pytest.raises(InputError, match=message) as err:
        load_expert(bad)
    assert str(bad) in str(err.value)
    assert "\n" not in str(err.value)


def test_shipped_configs_load_with_their_quick_profile():
    full = load_config("crowdnav")
    quick = load_config("crowdnav", profile="quick")
    assert full.schema == "crowdnav" and full.env_id == "xain/CrowdNav-v0"
    assert len(full.stages) >= 3 and "heldout" not in " ".join(full.stages)
    assert full.env_kwargs["backend"] == "fast"
    assert quick.total_timesteps < full.total_timesteps and quick.max_wall_minutes <= 1
    assert full.n_envs * full.ppo["n_steps"] % full.ppo["batch_size"] == 0
    assert load_config("cartpole").stages == []


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ('name = "x"\ntotal_timesteps = 10\n', "env: missing key 'id'"),
        ('total_timesteps = "many"\n[env]\nid = "CartPole-v1"\n', "total_timesteps"),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\n[ppo]\nlearning_rat = 0.1\n',
            "ppo.learning_rat",
        ),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\n[policy]\nactivation = "gelu"\n',
            "activation",
        ),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\n[curriculum]\nadvance_success = 2\n',
            "advance",
        ),
        ("total_timesteps = [\n", "not valid TOML"),
        # A misspelled key is an error with its position, not a silent default.
        (
            'total_timesteps = 10\nmax_wall_minute = 10\n[env]\nid = "CartPole-v1"\n',
            r"2:1: max_wall_minute: unknown key",
        ),
        (
            'total_timesteps = 10\nmax_wall_minutes = nan\n[env]\nid = "CartPole-v1"\n',
            r"2:1: max_wall_minutes: expected a finite",
        ),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\n[ppo]\nn_epochs = 0\n',
            r"5:1: ppo.n_epochs: must be positive",
        ),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\n[policy]\nnet_arch = [200000, 200000]\n',
            r"policy.net_arch: expected 1 to 8",
        ),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\nn_envs = 100000\n',
            r"4:1: env.n_envs: must be positive and at most 64",
        ),
        ('total_timesteps = 10\n[env]\nid = "os:system"\n', r"env.id: unknown env id"),
        ('total_timesteps = 10\n[env]\nid = "CartPole-v1"\nimport = "os"\n', r"env.import"),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\n[pretrain]\nteacher = "os:getcwd"\n',
            r"5:1: pretrain.teacher: unknown teacher",
        ),
        (
            'total_timesteps = 10\n[env]\nid = "CartPole-v1"\n[profiles.quick]\neval = { evry = 3 }\n',
            r"5:10: profiles.quick.eval.evry: unknown key",
        ),
    ],
)
def test_bad_config_names_file_and_key(tmp_path, text, where):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=where) as err:
        load_config(path)
    assert str(path) in str(err.value)


def test_unknown_config_and_profile(tmp_path):
    with pytest.raises(InputError, match="unknown training configuration"):
        load_config("nosuchenv")
    with pytest.raises(InputError, match="no profile 'fast'"):
        load_config("cartpole", profile="fast")


def _cartpole(**over):
    return load_config(
        "cartpole",
        overrides={"total_timesteps": 8192, "eval": {"every": 4096, "episodes": 4}, **over},
    )


def test_ppo_learns_cartpole_and_resumes_from_checkpoint(tmp_path):
    config = _cartpole(curriculum={"stop_success": 1.01})  # never stop early
    out = tmp_path / "e.zip"
    first = train(config, output=out, checkpoint_dir=tmp_path / "ck", progress=False)
    assert first["timesteps"] == 8192 and first["stop_reason"] == "timesteps"
    log = [json.loads(x) for x in (tmp_path / "ck" / "train.log").read_text().splitlines()]
    assert [r["timesteps"] for r in log] == [4096, 8192]
    expert = load_expert(out)
    # The output is the best evaluation on the final stage, recorded with its step count.
    assert expert.meta["provenance"]["timesteps"] == first["best"]["timesteps"]
    assert expert.meta["provenance"]["config"]["total_timesteps"] == 8192
    assert "optimizer.pt" not in zipfile.ZipFile(out).namelist()
    assert "optimizer.pt" in zipfile.ZipFile(tmp_path / "ck" / "checkpoint.zip").namelist()

    # Resume: the step counter, the log and the evaluation history continue.
    more = _cartpole(total_timesteps=12288, curriculum={"stop_success": 1.01})
    second = train(more, output=out, checkpoint_dir=tmp_path / "ck", resume=True, progress=False)
    assert second["timesteps"] == 12288
    log = [json.loads(x) for x in (tmp_path / "ck" / "train.log").read_text().splitlines()]
    assert [r["timesteps"] for r in log] == [4096, 8192, 12288]
    assert len(load_expert(out).meta["provenance"]["evaluations"]) == 3

    # Resume with another number of evaluation episodes: the best so far (on 4
    # episodes) is not comparable, so the first new evaluation replaces it.
    fewer = _cartpole(
        total_timesteps=16384,
        eval={"every": 4096, "episodes": 3},
        curriculum={"stop_success": 1.01},
    )
    third = train(fewer, output=out, checkpoint_dir=tmp_path / "ck", resume=True, progress=False)
    assert third["best"]["eval_episodes"] == 3
    assert third["best"]["timesteps"] == 16384

    # Learning happened: far above a random policy on the same seeds.
    rng = np.random.default_rng(0)
    random = run_episodes(lambda obs: rng.integers(0, 2, len(obs)), _env, n_episodes=10, seed=123)
    trained = run_episodes(load_expert(out).predict, _env, n_episodes=10, seed=123)
    assert np.mean([e.ret for e in trained]) > 3 * np.mean([e.ret for e in random])


def _eval_record(success, episodes):
    return {"timesteps": 0, "eval_success_rate": success, "eval_episodes": episodes}


def test_best_so_far_is_replaced_when_evaluated_on_other_episode_count():
    best = _eval_record(0.975, 40)
    # Same episode count: only a strictly higher success rate replaces the best.
    assert _is_new_best(best, _eval_record(1.0, 40), final=True)
    assert not _is_new_best(best, _eval_record(0.975, 40), final=True)
    assert not _is_new_best(best, _eval_record(0.9, 40), final=True)
    # Another episode count (a resume with a changed eval.episodes): not
    # comparable, so the new record replaces the best, even at a lower rate.
    assert _is_new_best(best, _eval_record(0.91, 100), final=True)
    assert _is_new_best(best, _eval_record(1.0, 100), final=True)
    # A best recorded without an episode count is not comparable either.
    assert _is_new_best({"eval_success_rate": 1.0}, _eval_record(0.5, 40), final=True)
    assert _is_new_best(None, _eval_record(0.0, 40), final=True)
    # Only the final curriculum stage counts.
    assert not _is_new_best(None, _eval_record(1.0, 40), final=False)
    assert not _is_new_best(best, _eval_record(0.5, 100), final=False)


def _env():
    import gymnasium

    return gymnasium.make("CartPole-v1")


def test_resume_without_checkpoint_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no checkpoint"):
        train(_cartpole(), output=tmp_path / "e.zip", checkpoint_dir=tmp_path / "ck", resume=True)


def test_run_episodes_is_independent_of_parallelism():
    rng_policy = lambda obs: (obs[:, 2] > 0).astype(int)  # noqa: E731
    a = run_episodes(rng_policy, _env, n_episodes=7, seed=5, n_parallel=1, record=True)
    b = run_episodes(rng_policy, _env, n_episodes=7, seed=5, n_parallel=4, record=True)
    assert [e.ret for e in a] == [e.ret for e in b]
    assert all(np.array_equal(x.states, y.states) for x, y in zip(a, b, strict=True))
    assert all(len(e.states) == e.length == len(e.actions) for e in a)


def test_save_expert_output_folder_must_exist(tmp_path):
    with pytest.raises(InputError, match="output folder"):
        save_expert(tmp_path / "no" / "e.zip", policy=_policy(), meta=META)


def test_training_is_seeded(tmp_path):
    """Same config and seed: the same weights, bit for bit (one torch thread, fixed seeds)."""
    config = load_config(
        "cartpole",
        overrides={"total_timesteps": 2048, "eval": {"every": 2048, "episodes": 2}},
    )
    hashes = []
    for k in range(2):
        train(
            config, output=tmp_path / f"e{k}.zip", checkpoint_dir=tmp_path / f"c{k}", progress=False
        )
        expert = load_expert(tmp_path / f"e{k}.zip")
        hashes.append({n: t.numpy().tobytes() for n, t in expert.policy.state_dict().items()})
    assert hashes[0].keys() == hashes[1].keys()
    assert all(hashes[0][n] == hashes[1][n] for n in hashes[0])


def test_select_last_outputs_the_last_checkpoint(tmp_path):
    # A run whose best evaluation is not its last: the output follows `select`.
    config = _cartpole(curriculum={"stop_success": 1.01})
    ck = tmp_path / "ck"
    train(config, output=tmp_path / "best.zip", checkpoint_dir=ck, progress=False)
    log = [json.loads(x) for x in (ck / "train.log").read_text().splitlines()]
    train(
        _cartpole(total_timesteps=12288, curriculum={"stop_success": 1.01}),
        output=tmp_path / "last.zip",
        checkpoint_dir=ck,
        resume=True,
        progress=False,
        select="last",
    )
    last = load_expert(tmp_path / "last.zip")
    ckpt = load_expert(ck / "checkpoint.zip")
    assert last.meta["provenance"]["timesteps"] == 12288
    assert last.meta["provenance"]["selected"] == "last"
    assert last.meta["provenance"]["selected_evaluation"]["timesteps"] == 12288
    a, b = last.policy.state_dict(), ckpt.policy.state_dict()
    assert all(a[n].numpy().tobytes() == b[n].numpy().tobytes() for n in a)
    assert len(log) == 2
    with pytest.raises(ValueError, match="select"):
        train(config, output=tmp_path / "x.zip", checkpoint_dir=ck, progress=False, select="worst")


def test_pretraining_shows_a_progress_bar_and_logs_through_it(capsys):
    from tqdm import tqdm

    from xain_verify.train import stage_env_factory
    from xain_verify.train._pretrain import pretrain

    env = {"id": "xain/CrowdNav-v0", "kwargs": {"backend": "fast", "action_set": 6}}
    make = stage_env_factory(env, "stage1")
    probe = make()
    policy = _policy(n_obs=probe.observation_space.shape[0], n_actions=6)
    probe.close()
    settings = {"teacher": "reactive", "rounds": 2, "episodes": 2, "epochs": 1, "batch_size": 64}
    summary = pretrain(
        policy, factories=[make], settings=settings, gamma=0.99, seed=0,
        log=lambda line: tqdm.write(line), progress=True,
    )  # fmt: skip
    err = capsys.readouterr()
    assert "pretrain" in err.err and "4/4" in err.err  # (1 rollout + 1 epoch) x 2 rounds
    assert err.out.count("pretrain round") == 2
    assert [r["round"] for r in summary["rounds"]] == [1, 2]
