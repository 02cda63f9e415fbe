"""PPO over a curriculum of stages, with evaluation, checkpoints and resume."""

from __future__ import annotations

import functools
import json
import os
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

from .._io import atomic_write_text, outside_transaction
from .._version import __version__
from ..exceptions import InputError
from ..sim.metrics import summarize
from ..sim.rollout import episode_success, run_episodes
from ._config import TrainConfig
from ._expert import load_expert, policy_kwargs, save_expert
from ._registry import import_env_module

__all__ = ["TrainerState", "checkpoint_files", "make_env", "train"]

CHECKPOINT = "checkpoint.zip"
BEST = "best.zip"
LOG = "train.log"


def checkpoint_files(folder) -> list[Path]:
    """The files a training run reads and writes in its checkpoint folder."""
    return [Path(folder) / name for name in (CHECKPOINT, BEST, LOG)]


def make_env(env_id: str, env_import: str = "", **kwargs):
    """``gymnasium.make(env_id, **kwargs)`` for an env of the registry (``_registry.ENVS``).

    Module level (not a closure) so that ``functools.partial`` of it pickles for
    subprocess envs.
    """
    import gymnasium

    import_env_module(env_id, env_import)
    return gymnasium.make(env_id, **kwargs)


def stage_env_factory(env: dict, stage: str | None, *, training: bool = False):
    """A picklable factory of one env of a stage, from an expert's or config's env record.

    ``training=True`` adds the training-only keyword arguments (reward shaping,
    shorter step limits of early stages); evaluation and extraction use the
    env as the scenario defines it.
    """
    kwargs = dict(env.get("kwargs", {}))
    if training:
        kwargs.update(env.get("train_kwargs", {}))
        kwargs.update(env.get("stage_kwargs", {}).get(stage, {}))
    if stage is not None:
        kwargs[env.get("stage_key", "scenario")] = stage
    return functools.partial(make_env, env["id"], env.get("import", ""), **kwargs)


def _env_record(config: TrainConfig) -> dict:
    return {
        "id": config.env_id,
        "import": config.env_import,
        "kwargs": config.env_kwargs,
        "train_kwargs": config.train_kwargs,
        "stage_kwargs": config.stage_kwargs,
        "stage_key": config.stage_key,
        "stages": config.stages,
    }


def _stage_assignment(config: TrainConfig, stage: int) -> list[str | None]:
    """Stage of each training env: the current one, and earlier ones for replay."""
    if not config.stages:
        return [None] * config.n_envs
    n_replay = round(config.n_envs * config.replay_fraction) if stage > 0 else 0
    n_replay = min(n_replay, config.n_envs - 1)
    current = [config.stages[stage]] * (config.n_envs - n_replay)
    replay = [config.stages[j % stage] for j in range(n_replay)] if n_replay else []
    return current + replay


def _vec_env(config: TrainConfig, stage: int, seed: int):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    env = _env_record(config)
    fns = [stage_env_factory(env, s, training=True) for s in _stage_assignment(config, stage)]
    if config.vec_env == "subproc":
        vec = SubprocVecEnv(fns, start_method="forkserver")
    else:
        vec = DummyVecEnv(fns)
    vec.seed(seed)
    return vec


class _Meter:
    """Counts finished training episodes and their successes since the last read."""

    def __init__(self) -> None:
        self.episodes = 0
        self.successes = 0
        self.returns: list[float] = []

    def read(self) -> dict:
        out = {
            "train_episodes": self.episodes,
            "train_success_rate": self.successes / self.episodes if self.episodes else 0.0,
        }
        self.episodes = self.successes = 0
        return out


def _callback(*, bar, meter: _Meter, deadline: float):
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            n = self.training_env.num_envs
            bar.update(n)
            for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
                if done:
                    truncated = bool(info.get("TimeLimit.truncated", False))
                    _, ok = episode_success(info, not truncated, truncated)
                    meter.episodes += 1
                    meter.successes += int(ok)
            return time.monotonic() < deadline

    return Progress()


def _evaluate(policy_predict, config: TrainConfig, stage: str | None, *, seed: int) -> dict:
    factory = stage_env_factory(_env_record(config), stage)
    episodes = run_episodes(
        policy_predict, factory, n_episodes=config.eval_episodes, seed=seed, n_parallel=8
    )
    return summarize(episodes)


def _is_new_best(best: dict | None, record: dict, final: bool) -> bool:
    """Whether the evaluation ``record`` replaces the best-so-far ``best``.

    Only evaluations on the final stage count. A best found with another number
    of evaluation episodes (a resume with a changed ``eval.episodes``) is not
    comparable: it is replaced. Otherwise the success rate must be strictly higher.
    """
    return final and (
        best is None
        or best.get("eval_episodes") != record["eval_episodes"]
        or record["eval_success_rate"] > best["eval_success_rate"]
    )


def _predict_fn(policy):
    import torch as th

    def predict(obs):
        with th.no_grad():
            logits = policy.get_distribution(th.as_tensor(obs)).distribution.logits
        return logits.argmax(-1).numpy()

    return predict


def _meta(config: TrainConfig, *, timesteps: int, wall: float, stage: int, history) -> dict:
    import gymnasium
    import stable_baselines3
    import torch

    schema = None
    if config.schema:
        from ..model import registered_schema

        s = registered_schema(config.schema)
        schema = {"name": s.name, "hash": s.hash}
    return {
        "architecture": {
            "algorithm": "PPO",
            "policy": "stable_baselines3.common.policies.ActorCriticPolicy",
            "net_arch": config.net_arch,
            "activation": config.activation,
            "scale_observations": config.scale_observations,
        },
        "env": _env_record(config),
        "schema": schema,
        "provenance": {
            "tool": f"xain-verify {__version__}",
            "config_name": config.name,
            "config": config.to_dict(),
            "seed": config.seed,
            "timesteps": int(timesteps),
            "wall_seconds": round(wall, 1),
            "stage": config.stages[stage] if config.stages else None,
            "evaluations": history,
            "versions": {
                "stable_baselines3": stable_baselines3.__version__,
                "torch": torch.__version__,
                "gymnasium": gymnasium.__version__,
            },
        },
    }


@dataclass
class TrainerState:
    """Where a training run is: a checkpoint's ``trainer.json``, read back on ``--resume``.

    ``timesteps`` and ``wall`` are the counts when the state was written (the
    model holds the live ones); ``stage`` indexes ``config.stages``, entered at
    ``stage_start`` steps; ``history`` is every evaluation record, ``best`` the
    best one on the final stage, ``pretrain`` the pretraining summary (once).
    """

    timesteps: int = 0
    stage: int = 0
    stage_start: int = 0
    wall: float = 0.0
    history: list = field(default_factory=list)
    best: dict | None = None
    pretrain: dict | None = None

    @classmethod
    def from_json(cls, doc: dict | None) -> TrainerState:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in (doc or {}).items() if k in known})

    def to_json(self, *, timesteps: int, wall: float) -> dict:
        out = {
            "timesteps": timesteps,
            "stage": self.stage,
            "stage_start": self.stage_start,
            "wall": wall,
            "history": self.history,
            "best": self.best,
        }
        if self.pretrain is not None:
            out["pretrain"] = self.pretrain
        return out


def _resume(ckdir: Path, config: TrainConfig):
    """The checkpoint to resume from and its trainer state.

    Raises
    ------
    InputError
        No checkpoint, or one made with another configuration.
    """
    path = ckdir / CHECKPOINT
    if not path.exists():
        raise InputError("no checkpoint to resume from", path=path, fix="train without --resume")
    ckpt = load_expert(path, with_optimizer=True)
    state = TrainerState.from_json(ckpt.member("trainer.json"))
    if ckpt.meta.get("provenance", {}).get("config_name") != config.name:
        raise InputError(
            "checkpoint was made with another configuration", path=path, where="config_name"
        )
    return ckpt, state


def _pretrain_once(model, config: TrainConfig, state: TrainerState, *, log, progress) -> None:
    """Imitate the teacher before PPO (``[pretrain]``), unless this run already did."""
    from ._pretrain import pretrain

    t0 = time.monotonic()
    record = _env_record(config)
    summary = pretrain(
        model.policy,
        factories=[stage_env_factory(record, s, training=True) for s in config.stages or [None]],
        settings=config.pretrain,
        gamma=float(config.ppo.get("gamma", 0.99)),
        seed=config.seed,
        log=log,
        progress=progress,
    )
    summary["seconds"] = round(time.monotonic() - t0, 1)
    state.pretrain = summary
    state.wall += summary["seconds"]


def train(
    config: TrainConfig,
    *,
    output: str | os.PathLike[str],
    checkpoint_dir: str | os.PathLike[str],
    resume: bool = False,
    progress: bool = True,
    log=None,
    select: str = "best",
) -> dict:
    """Train a PPO expert over ``config``'s curriculum and write the expert file.

    Every ``config.eval_every`` steps the deterministic policy is evaluated on
    the current stage (``eval_episodes`` fixed seeds); the curriculum advances
    when the success rate reaches ``advance_success`` (after at least
    ``min_stage_timesteps`` on the stage). Training stops at
    ``total_timesteps``, at the wall budget, or when the final stage reaches
    ``stop_success``. A checkpoint (weights, optimizer, trainer state) is
    written after each evaluation; the best evaluation on the final stage is
    kept as ``best.zip`` and becomes the output (``select="last"``: the last
    checkpoint instead).

    Parameters
    ----------
    config : TrainConfig
    output : path-like
        The expert ``.zip`` to write.
    checkpoint_dir : path-like
        Folder of ``checkpoint.zip``, ``best.zip`` and ``train.log`` (JSON lines).
    resume : bool
        Continue from ``checkpoint_dir/checkpoint.zip``.
    progress : bool
        Show a progress bar on stderr.
    log : callable, optional
        Receives one human-readable line per evaluation (default: stderr).
    select : {"best", "last"}, default="best"
        Which checkpoint becomes the output: the best evaluation on the final
        stage, or the last one (for an expert made for a behaviour other than
        success, such as the freezing expert of Table II).

    Returns
    -------
    dict
        Summary: timesteps, wall seconds, final stage, the last, best and selected
        evaluations, output hash.
    """
    if select not in ("best", "last"):
        raise ValueError(f"select must be 'best' or 'last', got {select!r}")
    import torch as th
    from stable_baselines3 import PPO
    from tqdm import tqdm

    log = log or (lambda line: tqdm.write(line, file=sys.stderr))  # through the bars
    th.set_num_threads(1)  # the machine is shared; PPO on a small MLP gains nothing from more
    output = Path(output)
    if not output.parent.is_dir():
        raise InputError("the output folder does not exist", path=output)
    ckdir = Path(checkpoint_dir)
    ckdir.mkdir(parents=True, exist_ok=True)
    if config.vec_env == "subproc" and config.n_envs > 2:
        raise InputError(
            "subproc envs are limited to 2 processes on this machine",
            where="env.n_envs",
            path=config.source,
        )

    ckpt, state = _resume(ckdir, config) if resume else (None, TrainerState())

    import_env_module(config.env_id, config.env_import)

    vec = _vec_env(config, state.stage, config.seed + state.timesteps)
    model = PPO(
        "MlpPolicy",
        vec,
        seed=config.seed,
        device="cpu",
        verbose=0,
        policy_kwargs=policy_kwargs(
            net_arch=config.net_arch,
            activation=config.activation,
            scale_observations=config.scale_observations,
        ),
        **config.ppo,
    )
    if ckpt is not None:
        model.policy.load_state_dict(ckpt.policy.state_dict())
        if ckpt.optimizer_state is not None:
            model.policy.optimizer.load_state_dict(ckpt.optimizer_state)
        model.num_timesteps = int(state.timesteps)

    if config.pretrain and not state.pretrain:
        _pretrain_once(model, config, state, log=log, progress=progress)

    eval_seed = 1_000_000 + 1000 * config.seed
    started = time.monotonic() - state.wall
    deadline = started + 60.0 * config.max_wall_minutes
    meter = _Meter()
    bar = tqdm(
        total=config.total_timesteps,
        initial=model.num_timesteps,
        unit="step",
        unit_scale=True,
        disable=not progress,
        mininterval=1.0 if sys.stderr.isatty() else 30.0,
        dynamic_ncols=True,
    )
    callback = _callback(bar=bar, meter=meter, deadline=deadline)
    n_stages = max(1, len(config.stages))
    stop_reason = "timesteps"
    predict = _predict_fn(model.policy)

    def save(path: Path) -> str:  # a checkpoint: kept after Ctrl-C, for --resume
        wall = time.monotonic() - started
        with outside_transaction():
            return _save_checkpoint(path, wall)

    def _save_checkpoint(path: Path, wall: float) -> str:
        return save_expert(
            path,
            policy=model.policy,
            optimizer=model.policy.optimizer,
            meta=_meta(
                config,
                timesteps=model.num_timesteps,
                wall=wall,
                stage=state.stage,
                history=state.history,
            ),
            extra={"trainer.json": state.to_json(timesteps=model.num_timesteps, wall=wall)},
        )

    try:
        while model.num_timesteps < config.total_timesteps:
            if time.monotonic() >= deadline:
                stop_reason = "wall budget"
                break
            chunk = min(config.eval_every, config.total_timesteps - model.num_timesteps)
            model.learn(chunk, reset_num_timesteps=False, callback=callback, progress_bar=False)
            stage = state.stage
            name = config.stages[stage] if config.stages else None
            model.policy.set_training_mode(False)
            ev = _evaluate(predict, config, name, seed=eval_seed)
            record = {
                "timesteps": int(model.num_timesteps),
                "wall_seconds": round(time.monotonic() - started, 1),
                "stage": name,
                **meter.read(),
                **{f"eval_{k}": v for k, v in ev.items() if k != "events"},
                "eval_events": ev["events"],
            }
            state.history.append(record)
            # The whole log rewritten atomically: an interrupt never leaves half a line.
            with outside_transaction():
                atomic_write_text(ckdir / LOG, "".join(json.dumps(r) + "\n" for r in state.history))
            bar.set_postfix(stage=name, success=f"{ev['success_rate']:.2f}")
            log(
                f"[{record['wall_seconds']:7.0f}s] step {model.num_timesteps:>9,} stage {name}: "
                f"eval success {ev['success_rate']:.2f} return {ev['mean_return']:.2f} "
                f"len {ev['mean_length']:.0f} {ev['events']}; "
                f"train success {record['train_success_rate']:.2f} ({record['train_episodes']} ep)"
            )
            final = stage == n_stages - 1
            if _is_new_best(state.best, record, final):
                state.best = record
                save(ckdir / BEST)
            save(ckdir / CHECKPOINT)
            if final and ev["success_rate"] >= config.stop_success:
                stop_reason = "target reached"
                break
            on_stage = model.num_timesteps - state.stage_start
            if (
                not final
                and ev["success_rate"] >= config.advance_success
                and on_stage >= config.min_stage_timesteps
            ):
                state.stage += 1
                state.stage_start = model.num_timesteps
                log(f"curriculum: advancing to stage {config.stages[state.stage]}")
                model.set_env(_vec_env(config, state.stage, config.seed + model.num_timesteps))
        else:
            stop_reason = "timesteps"
    finally:
        bar.close()
    if time.monotonic() >= deadline and stop_reason == "timesteps":
        stop_reason = "wall budget"
    best = ckdir / BEST
    source = best if best.exists() and select == "best" else ckdir / CHECKPOINT
    if not source.exists():
        save(source)
    last = state.history[-1] if state.history else None
    selected = (state.best if select == "best" else None) or last
    # The output is the checkpoint without optimizer or trainer state.
    chosen = load_expert(source)
    meta = dict(chosen.meta)
    # "timesteps" is the chosen checkpoint's; the history is the whole run's.
    meta["provenance"] = {
        **meta["provenance"],
        "stop_reason": stop_reason,
        "timesteps_total": int(model.num_timesteps),
        "wall_seconds_total": round(time.monotonic() - started, 1),
        "evaluations": state.history,
        "selected": select,
        "selected_evaluation": selected,
        "pretrain": state.pretrain,
    }
    for key in ("format", "format_version", "observation", "n_actions"):
        meta.pop(key, None)
    digest = save_expert(output, policy=chosen.policy, meta=meta)
    model.env.close()
    return {
        "timesteps": int(model.num_timesteps),
        "wall_seconds": round(time.monotonic() - started, 1),
        "stage": state.stage,
        "stop_reason": stop_reason,
        "last_evaluation": last,
        "best": state.best,
        "selected_evaluation": selected,
        "output": str(output),
        "sha256": digest,
    }
