"""Training configuration: a TOML file with documented hyperparameters.

The shipped configurations live in ``xain_verify/train/configs/NAME.toml``
(``crowdnav`` and ``cartpole``); ``--config FILE`` reads any other. A file may
define profiles (``[profiles.quick]``) whose keys override the top-level
tables, for example a short CI run.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from pathlib import Path

from .._io import read_toml, resolve_data_file
from ..exceptions import InputError

__all__ = ["CONFIG_DIR", "TrainConfig", "available_configs", "load_config"]

CONFIG_DIR = Path(__file__).with_name("configs")

_ACTIVATIONS = ("tanh", "relu")
_VEC_ENVS = ("dummy", "subproc")
#: PPO keyword arguments accepted from ``[ppo]`` (passed to stable-baselines3 as given).
_PPO_KEYS = {
    "learning_rate": float,
    "n_steps": int,
    "batch_size": int,
    "n_epochs": int,
    "gamma": float,
    "gae_lambda": float,
    "clip_range": float,
    "ent_coef": float,
    "vf_coef": float,
    "max_grad_norm": float,
    "target_kl": float,
}

#: ``[pretrain]`` keys (the behaviour-cloning warm start, see ``_pretrain.py``).
_PRETRAIN_KEYS = {
    "teacher": str,
    "rounds": int,
    "episodes": int,
    "epochs": int,
    "batch_size": int,
    "learning_rate": float,
    "value_coef": float,
}


@dataclass(frozen=True)
class TrainConfig:
    """A validated training configuration; see ``configs/crowdnav.toml`` for every key.

    Attributes
    ----------
    name : str
        Configuration name (recorded in the expert's provenance).
    seed : int
        Seed of PPO, the training environments and the evaluation episodes.
    total_timesteps : int
        Environment steps at most (over all stages).
    max_wall_minutes : float
        Wall-clock budget; training stops (and saves) when it is used up.
    env_id, env_import : str
        gymnasium id, and the module whose import registers it (may be empty).
    env_kwargs : dict
        Keyword arguments for ``gymnasium.make`` shared by every stage, in
        training, evaluation and extraction alike (backend, action set).
    train_kwargs : dict
        More keyword arguments for the training envs only (reward shaping).
    stage_kwargs : dict
        Per stage name, keyword arguments for its training envs only (e.g. a
        shorter ``max_steps`` on the first stage).
    schema : str or None
        Policy schema the observations follow (``crowdnav``), if any.
    n_envs, vec_env : int, str
        Parallel training environments and how they run (``dummy``: in this
        process; ``subproc``: at most two worker processes).
    stage_key : str
        ``gymnasium.make`` keyword that selects a curriculum stage.
    stages : list of str
        Curriculum stages, easiest first; empty for a single-task env.
    advance_success : float
        Success rate (deterministic evaluation) at which the curriculum advances.
    stop_success : float
        Success rate on the final stage at which training stops early
        (above 1: never; the default).
    min_stage_timesteps : int
        Steps spent on a stage before it may be left.
    replay_fraction : float
        Fraction of the training envs that replay earlier stages (against forgetting).
    eval_every, eval_episodes : int
        Evaluation period (steps) and episodes per evaluation.
    ppo : dict
        stable-baselines3 PPO keyword arguments.
    net_arch : list of int
        Hidden layers of the policy and of the value network (separate networks).
    activation : {"tanh", "relu"}
    scale_observations : bool
        Map bounded observation features to [-1, 1] inside the network.
    pretrain : dict
        The behaviour-cloning warm start (empty: PPO from scratch); keys
        ``teacher`` (``"module:Class"``), ``rounds``, ``episodes``, ``epochs``,
        ``batch_size``, ``learning_rate``, ``value_coef``.
    """

    name: str
    seed: int
    total_timesteps: int
    max_wall_minutes: float
    env_id: str
    env_import: str
    env_kwargs: dict
    train_kwargs: dict
    stage_kwargs: dict
    schema: str | None
    n_envs: int
    vec_env: str
    stage_key: str
    stages: list[str]
    advance_success: float
    stop_success: float
    min_stage_timesteps: int
    replay_fraction: float
    eval_every: int
    eval_episodes: int
    ppo: dict
    net_arch: list[int]
    activation: str
    scale_observations: bool
    pretrain: dict = field(default_factory=dict)
    source: str = ""
    raw: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """The resolved configuration as plain JSON (profiles and overrides applied)."""
        return copy.deepcopy(self.raw)


def available_configs() -> list[str]:
    """Names of the shipped training configurations."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_config(
    name_or_path: str | os.PathLike[str],
    *,
    profile: str | None = None,
    overrides: dict | None = None,
) -> TrainConfig:
    """Read and validate a training configuration.

    Parameters
    ----------
    name_or_path : str or path-like
        A shipped name (``crowdnav``) or a ``.toml`` path.
    profile : str, optional
        A ``[profiles.NAME]`` table to apply over the top-level keys.
    overrides : dict, optional
        Nested keys to apply last (e.g. ``{"total_timesteps": 10_000}``).

    Raises
    ------
    InputError
        Naming the file and the key of the first problem.
    """
    path = resolve_data_file(name_or_path, folder=CONFIG_DIR, kind="training configuration")
    doc, _ = read_toml(path, kind="training configuration")
    profiles = doc.pop("profiles", {})
    if profile is not None:
        if profile not in profiles:
            raise InputError(
                f"no profile {profile!r}",
                path=path,
                where="profiles",
                fix=f"profiles defined: {', '.join(profiles) or 'none'}",
            )
        doc = _merge(doc, profiles[profile])
    if overrides:
        doc = _merge(doc, overrides)
    try:
        return _build(doc, path)
    except InputError as exc:
        raise exc.located(path=path) from None


def _get(doc: dict, key: str, kind, default=...):
    node = doc
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.get(part, {})
        if not isinstance(node, dict):
            raise InputError("expected a table", where=part)
    if parts[-1] not in node:
        if default is ...:
            raise InputError("missing key", where=key)
        return default
    value = node[parts[-1]]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if kind is not None and (
        not isinstance(value, kind) or isinstance(value, bool) != (kind is bool)
    ):
        raise InputError(f"expected {kind.__name__}, got {value!r}", where=key)
    return value


def _build(doc: dict, path: Path) -> TrainConfig:
    def positive(key, kind, default=...):
        v = _get(doc, key, kind, default)
        if v is not None and v <= 0:
            raise InputError(f"must be positive, got {v}", where=key)
        return v

    def fraction(key, default=..., *, upper=1.0):
        v = _get(doc, key, float, default)
        if not 0.0 <= v <= upper:
            raise InputError(f"must be in [0, {upper:g}], got {v}", where=key)
        return v

    ppo_doc = _get(doc, "ppo", dict, {})
    ppo = {}
    for key in ppo_doc:
        if key not in _PPO_KEYS:
            raise InputError(
                "unknown PPO hyperparameter",
                where=f"ppo.{key}",
                fix=f"known: {', '.join(_PPO_KEYS)}",
            )
        ppo[key] = _get(doc, f"ppo.{key}", _PPO_KEYS[key])
    net_arch = _get(doc, "policy.net_arch", list, [64, 64])
    if not net_arch or not all(isinstance(n, int) and n > 0 for n in net_arch):
        raise InputError("expected a list of positive layer sizes", where="policy.net_arch")
    activation = _get(doc, "policy.activation", str, "tanh")
    if activation not in _ACTIVATIONS:
        raise InputError(f"unknown activation {activation!r}", where="policy.activation")
    vec_env = _get(doc, "env.vec_env", str, "dummy")
    if vec_env not in _VEC_ENVS:
        raise InputError(f"expected one of {_VEC_ENVS}", where="env.vec_env")
    stages = _get(doc, "curriculum.stages", list, [])
    if not all(isinstance(s, str) and s for s in stages):
        raise InputError("expected a list of stage names", where="curriculum.stages")
    pretrain = _get(doc, "pretrain", dict, {})
    for key in pretrain:
        if key not in _PRETRAIN_KEYS:
            raise InputError(
                "unknown key", where=f"pretrain.{key}", fix=f"known: {', '.join(_PRETRAIN_KEYS)}"
            )
        kind = _PRETRAIN_KEYS[key]
        value = _get(doc, f"pretrain.{key}", kind)
        if kind is not str and value <= 0:
            raise InputError(f"must be positive, got {value}", where=f"pretrain.{key}")
    if pretrain and ":" not in pretrain.get("teacher", ""):
        raise InputError("expected 'module:Class'", where="pretrain.teacher")
    stage_kwargs = _get(doc, "curriculum.stage_kwargs", dict, {})
    # Entries of stages a profile leaves out are allowed (and unused).
    for name, value in stage_kwargs.items():
        if not isinstance(value, dict):
            raise InputError("expected a table", where=f"curriculum.stage_kwargs.{name}")
    n_envs = positive("env.n_envs", int, 8)
    batch = ppo.get("batch_size", 64)
    if (n_envs * ppo.get("n_steps", 2048)) % batch:
        raise InputError(
            f"n_envs * n_steps must be a multiple of batch_size ({batch})", where="ppo.batch_size"
        )
    return TrainConfig(
        name=_get(doc, "name", str, path.stem),
        seed=_get(doc, "seed", int, 0),
        total_timesteps=positive("total_timesteps", int),
        max_wall_minutes=positive("max_wall_minutes", float, 60.0),
        env_id=_get(doc, "env.id", str),
        env_import=_get(doc, "env.import", str, ""),
        env_kwargs=_get(doc, "env.kwargs", dict, {}),
        train_kwargs=_get(doc, "env.train_kwargs", dict, {}),
        stage_kwargs=stage_kwargs,
        schema=_get(doc, "env.schema", str, None),
        n_envs=n_envs,
        vec_env=vec_env,
        stage_key=_get(doc, "curriculum.stage_key", str, "scenario"),
        stages=list(stages),
        advance_success=fraction("curriculum.advance_success", 0.9),
        stop_success=fraction("curriculum.stop_success", 2.0, upper=2.0),
        min_stage_timesteps=_get(doc, "curriculum.min_stage_timesteps", int, 0),
        replay_fraction=fraction("curriculum.replay_fraction", 0.0),
        eval_every=positive("eval.every", int, 50_000),
        eval_episodes=positive("eval.episodes", int, 20),
        ppo=ppo,
        net_arch=list(net_arch),
        activation=activation,
        scale_observations=_get(doc, "policy.scale_observations", bool, True),
        pretrain=pretrain,
        source=str(path),
        raw=doc,
    )
