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

from .._io import TableReader, read_toml, resolve_data_file
from .._limits import (
    MAX_ENVS,
    MAX_EPISODES,
    MAX_LAYER_UNITS,
    MAX_LAYERS,
    MAX_ROUNDS,
    MAX_SAMPLES,
    MAX_SEED,
    MAX_TIMESTEPS,
    MAX_WALL_MINUTES,
)
from ..exceptions import InputError
from ._registry import TEACHERS, env_module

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

#: PPO hyperparameters that must be positive (the others must be at least 0).
_PPO_POSITIVE = {"learning_rate", "n_steps", "batch_size", "n_epochs", "target_kl"}
_PPO_CAPS = {
    "n_steps": MAX_SAMPLES,
    "batch_size": MAX_SAMPLES,
    "n_epochs": MAX_ROUNDS,
    "gamma": 1.0,
    "gae_lambda": 1.0,
    "learning_rate": 1.0,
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
_PRETRAIN_CAPS = {
    "rounds": MAX_ROUNDS,
    "episodes": MAX_EPISODES,
    "epochs": MAX_ROUNDS,
    "batch_size": MAX_SAMPLES,
    "learning_rate": 1.0,
    "value_coef": 1e6,
}
#: A wall budget of a year at most (a guard against typos such as 6e9).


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

    Every key is checked by the shared strict reader
    (:class:`~xain_verify._io.TableReader`): unknown keys are refused (a
    misspelled ``max_wall_minute`` is an error, not the default), numbers must
    be finite and within the caps of :mod:`xain_verify._limits`, and messages
    give ``FILE:LINE:COLUMN: KEY``. Env ids and teachers must be registered
    names (``_registry.py``); nothing the file names is imported.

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
        Naming the file, the position and the key of the first problem.
    """
    path = resolve_data_file(name_or_path, folder=CONFIG_DIR, kind="training configuration")
    doc, text = read_toml(path, kind="training configuration")
    base = TableReader(path, doc, text=text)
    profiles = base.get(doc, "profiles", dict, "", default={})
    doc = {k: v for k, v in doc.items() if k != "profiles"}
    _check_keys(base, doc, _SCHEMA, "")
    for name in profiles:
        _check_keys(base, base.get(profiles, name, dict, "profiles"), _SCHEMA, f"profiles.{name}")
    roots = ("",)
    if profile is not None:
        if profile not in profiles:
            raise InputError(
                f"no profile {profile!r}",
                path=path,
                where="profiles",
                fix=f"profiles defined: {', '.join(profiles) or 'none'}",
            )
        doc = _merge(doc, profiles[profile])
        roots = (f"profiles.{profile}", "")
    if overrides:
        doc = _merge(doc, overrides)
    return _Builder(path, doc, text=text, roots=roots).build()


#: The keys of a configuration: a table's keys, ``None`` for a value, ``...`` for
#: a table of free keys (env keyword arguments, checked by the env itself).
_SCHEMA = {
    "name": None,
    "seed": None,
    "total_timesteps": None,
    "max_wall_minutes": None,
    "env": {
        "id": None,
        "import": None,
        "schema": None,
        "kwargs": ...,
        "train_kwargs": ...,
        "n_envs": None,
        "vec_env": None,
    },
    "curriculum": {
        "stage_key": None,
        "stages": None,
        "stage_kwargs": ...,
        "advance_success": None,
        "stop_success": None,
        "min_stage_timesteps": None,
        "replay_fraction": None,
    },
    "eval": {"every": None, "episodes": None},
    "ppo": dict.fromkeys(_PPO_KEYS),
    "policy": {"net_arch": None, "activation": None, "scale_observations": None},
    "pretrain": dict.fromkeys(_PRETRAIN_KEYS),
}


def _check_keys(reader: TableReader, t: dict, schema: dict, where: str) -> None:
    reader.table(t, where, set(schema))
    for key, sub in schema.items():
        if isinstance(sub, dict) and key in t:
            place = f"{where}.{key}" if where else key
            _check_keys(reader, reader.get(t, key, dict, where), sub, place)


class _Builder(TableReader):
    """Turns the merged tables of a configuration into a :class:`TrainConfig`."""

    def value(self, dotted: str, kind, default=...):
        *tables, key = dotted.split(".")
        t, where = self.data, ""
        for name in tables:
            t = self.get(t, name, dict, where, default={})
            where = f"{where}.{name}" if where else name
        value = self.get(t, key, (int, float) if kind is float else kind, where, default)
        return float(value) if kind is float and value is not None else value

    def number(self, dotted: str, kind, default=..., *, low=None, high=None):
        """A number in ``[low, high]``."""
        v = self.value(dotted, kind, default)
        if (low is not None and v < low) or (high is not None and v > high):
            lo = "" if low is None else f"at least {low:,}"
            hi = "" if high is None else f"at most {high:,}"
            raise self.error(dotted, f"must be {' and '.join(x for x in (lo, hi) if x)}, got {v}")
        return v

    def positive(self, dotted: str, kind, default=..., *, high=None):
        v = self.value(dotted, kind, default)
        if v <= 0 or (high is not None and v > high):
            cap = f" and at most {high:,}" if high is not None else ""
            raise self.error(dotted, f"must be positive{cap}, got {v}")
        return v

    def schema_name(self, dotted: str) -> str | None:
        """A registered schema name, never a path (a reference inside a file)."""
        from ..model import registered_schema

        name = self.value(dotted, str, None)
        if name is not None:
            try:
                registered_schema(name)
            except InputError as exc:
                raise self.error(dotted, exc.problem, "use a shipped schema name") from None
        return name

    def choice(self, dotted: str, choices, default):
        v = self.value(dotted, str, default)
        if v not in choices:
            raise self.error(dotted, f"unknown value {v!r}", fix=f"use one of {', '.join(choices)}")
        return v

    def build(self) -> TrainConfig:
        path = self.path
        ppo = {}
        for key, kind in _PPO_KEYS.items():
            if key in self.value("ppo", dict, {}):
                high = _PPO_CAPS.get(key)
                ppo[key] = (
                    self.positive(f"ppo.{key}", kind, high=high)
                    if key in _PPO_POSITIVE
                    else self.number(f"ppo.{key}", kind, low=0.0, high=high)
                )
        net_arch = self.value("policy.net_arch", list, [64, 64])
        if not (
            0 < len(net_arch) <= MAX_LAYERS
            and all(type(n) is int and 0 < n <= MAX_LAYER_UNITS for n in net_arch)
        ):
            raise self.error(
                "policy.net_arch",
                f"expected 1 to {MAX_LAYERS} layer sizes from 1 to {MAX_LAYER_UNITS}",
            )
        activation = self.choice("policy.activation", _ACTIVATIONS, "tanh")
        vec_env = self.choice("env.vec_env", _VEC_ENVS, "dummy")
        stages = self.value("curriculum.stages", list, [])
        if not all(isinstance(s, str) and s for s in stages):
            raise self.error("curriculum.stages", "expected a list of stage names")
        pretrain = dict(self.value("pretrain", dict, {}))
        for key, kind in _PRETRAIN_KEYS.items():
            if key in pretrain and kind is not str:
                pretrain[key] = self.positive(f"pretrain.{key}", kind, high=_PRETRAIN_CAPS[key])
        if pretrain:
            teacher = self.value("pretrain.teacher", str)
            if teacher not in TEACHERS:
                raise self.error(
                    "pretrain.teacher",
                    f"unknown teacher {teacher!r}",
                    fix=f"use one of {', '.join(TEACHERS)} (files never name code to import)",
                )
        stage_kwargs = self.value("curriculum.stage_kwargs", dict, {})
        # Entries of stages a profile leaves out are allowed (and unused).
        for name in stage_kwargs:
            self.value(f"curriculum.stage_kwargs.{name}", dict)
        env_id = self.value("env.id", str)
        env_import = self.value("env.import", str, "")
        try:
            env_module(env_id, env_import)
        except InputError as exc:
            raise self.error(exc.where, exc.problem, exc.fix) from None
        n_envs = self.positive("env.n_envs", int, 8, high=MAX_ENVS)
        batch = ppo.get("batch_size", 64)
        if (n_envs * ppo.get("n_steps", 2048)) % batch:
            raise self.error(
                "ppo.batch_size", f"n_envs * n_steps must be a multiple of batch_size ({batch})"
            )
        return TrainConfig(
            name=self.value("name", str, path.stem),
            seed=self.number("seed", int, 0, low=0, high=MAX_SEED),
            total_timesteps=self.positive("total_timesteps", int, high=MAX_TIMESTEPS),
            max_wall_minutes=self.positive("max_wall_minutes", float, 60.0, high=MAX_WALL_MINUTES),
            env_id=env_id,
            env_import=env_import,
            env_kwargs=self.value("env.kwargs", dict, {}),
            train_kwargs=self.value("env.train_kwargs", dict, {}),
            stage_kwargs=stage_kwargs,
            schema=self.schema_name("env.schema"),
            n_envs=n_envs,
            vec_env=vec_env,
            stage_key=self.value("curriculum.stage_key", str, "scenario"),
            stages=list(stages),
            advance_success=self.number("curriculum.advance_success", float, 0.9, low=0, high=1),
            stop_success=self.number("curriculum.stop_success", float, 2.0, low=0, high=2),
            min_stage_timesteps=self.number(
                "curriculum.min_stage_timesteps", int, 0, low=0, high=MAX_TIMESTEPS
            ),
            replay_fraction=self.number("curriculum.replay_fraction", float, 0.0, low=0, high=1),
            eval_every=self.positive("eval.every", int, 50_000, high=MAX_TIMESTEPS),
            eval_episodes=self.positive("eval.episodes", int, 20, high=MAX_EPISODES),
            ppo=ppo,
            net_arch=list(net_arch),
            activation=activation,
            scale_observations=self.value("policy.scale_observations", bool, True),
            pretrain=pretrain,
            source=str(path),
            raw=self.data,
        )
