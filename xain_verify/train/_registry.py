"""The environments and teachers a training config or an expert file may name.

Files are data, never code: an expert's ``expert.json`` and a training config
name their env and their pretraining teacher, and these names are looked up
here. Nothing a file contains is imported or evaluated: gymnasium's
``"module:Env"`` ids and an ``env.import`` of any other module are refused
(``gymnasium.make`` would import the module named in such an id). To train on
another env, add it to :data:`ENVS` (the module whose import registers it).
"""

from __future__ import annotations

import importlib

from ..exceptions import InputError

__all__ = [
    "ENVS",
    "TEACHERS",
    "check_env_record",
    "env_module",
    "import_env_module",
    "make_teacher",
]

#: gymnasium id -> the package module whose import registers it ("" : gymnasium's own).
ENVS = {
    "xain/CrowdNav-v0": "xain_verify.sim",
    "xain/Warehouse-v0": "xain_verify.sim",
    "CartPole-v1": "",
}


def _reactive():
    from ..sim import CrowdNavEnv

    return CrowdNavEnv.baseline()


def _follow():
    from ..sim import WarehouseEnv

    return WarehouseEnv.baseline()


def _planner():
    from ..sim.planner import Planner

    return Planner()


#: Teacher name -> factory. A teacher with ``privileged = True`` (the planner)
#: reads the env, not the observation: it labels through ``log_probs(env)``
#: during rollouts (``run_episodes(labeller=...)``) instead of ``predict(obs)``. ``"xain_verify.sim.baseline:ReactiveController"`` is
#: the spelling of configs written before the registry, kept as an alias.
TEACHERS = {
    "reactive": _reactive,
    "xain_verify.sim.baseline:ReactiveController": _reactive,
    "follow": _follow,
    "planner": _planner,
}


def env_module(env_id, env_import="", *, where: str = "env") -> str:
    """The module to import for ``env_id`` (``""``: none); refuse an unregistered id.

    ``env_import``, the module a file asks for, must be empty or the registered one.
    """
    if not isinstance(env_id, str) or env_id not in ENVS:
        raise InputError(
            f"unknown env id {env_id!r}",
            where=f"{where}.id",
            fix=f"use one of {', '.join(ENVS)} (files never name code to import)",
        )
    module = ENVS[env_id]
    if env_import not in ("", None, module):
        raise InputError(
            f"env.import {env_import!r} is not the module of {env_id!r}",
            where=f"{where}.import",
            fix=f"remove it or set it to {module!r}; files never name code to import",
        )
    return module


def import_env_module(env_id, env_import="") -> None:
    """Import what registers ``env_id`` with gymnasium (a module of this package)."""
    module = env_module(env_id, env_import)
    if module:
        importlib.import_module(module)


def check_env_record(env, *, where: str) -> dict:
    """Validate an env record (``id``, ``import``, ``kwargs``, stages) from a file; return it."""
    if not isinstance(env, dict):
        raise InputError("expected an object", where=where)
    env_module(env.get("id"), env.get("import", ""), where=where)
    for key, kind in (
        ("kwargs", dict),
        ("train_kwargs", dict),
        ("stage_kwargs", dict),
        ("stage_key", str),
        ("stages", list),
    ):
        if key in env and not isinstance(env[key], kind):
            raise InputError(f"expected {kind.__name__}", where=f"{where}.{key}")
    if not all(isinstance(s, str) for s in env.get("stages", [])):
        raise InputError("expected a list of stage names", where=f"{where}.stages")
    return env


def make_teacher(name: str):
    """A new teacher controller (with ``predict``) from its registered name."""
    if name not in TEACHERS:
        raise InputError(
            f"unknown teacher {name!r}",
            where="pretrain.teacher",
            fix=f"use one of {', '.join(TEACHERS)}",
        )
    return TEACHERS[name]()
