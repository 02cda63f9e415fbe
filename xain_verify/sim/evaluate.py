"""Evaluate policies in a scenario: trajectories and the Table-I summary.

Every policy kind (a tree, an expert, the built-in baseline) is used through
one small protocol, :class:`Policy`: ``predict(obs_batch) -> actions``, and
rolled out through the one rollout path, :func:`~xain_verify.sim.rollout.run_episodes`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import InputError
from ..model import load_schema
from ._scenario import load_scenario
from .metrics import Trajectory, summarize
from .rollout import run_episodes

__all__ = ["EvalResult", "Policy", "evaluate", "load_policy"]


@runtime_checkable
class Policy(Protocol):
    """Anything that maps a batch of observations ``(n, 213)`` to ``n`` action indices."""

    def predict(self, obs_batch: np.ndarray) -> np.ndarray: ...


@dataclass
class EvalResult:
    """Trajectories of an evaluation, their layouts, and the Table-I summary."""

    trajectories: list[Trajectory]
    layouts: list
    summary: dict


def load_policy(spec: str | os.PathLike[str]) -> Policy:
    """Resolve a policy argument: ``"baseline"``, a tree ``.json`` or an expert ``.zip``.

    Raises
    ------
    InputError
        If the file is missing or of an unknown kind, the tree is not over the
        ``crowdnav`` schema, or the ``train`` extra needed for experts is missing.
    """
    text = os.fspath(spec)
    if text == "baseline":
        from .crowdnav import CrowdNavEnv

        return CrowdNavEnv.baseline()
    path = Path(text)
    if not path.is_file():
        raise InputError(
            "no such policy file", path=path, fix="give a tree .json, an expert .zip or 'baseline'"
        )
    if path.suffix == ".json":
        from ..model import TreePolicy

        tree = TreePolicy.load(path)
        if tree.schema.name != "crowdnav":
            raise InputError(
                f"the tree is over schema {tree.schema.name!r}; the simulator speaks 'crowdnav'",
                path=path,
            )
        return tree
    if path.suffix == ".zip":
        try:
            from ..train import load_expert
        except ImportError as exc:
            raise InputError(
                f"loading an expert needs the train extra ({exc})",
                path=path,
                fix="pip install 'xain-verify[train]'",
            ) from None
        return load_expert(path)
    raise InputError(
        f"unknown policy file type {path.suffix!r}",
        path=path,
        fix="give a tree .json, an expert .zip or 'baseline'",
    )


def evaluate(
    policy: Policy,
    *,
    scenario,
    episodes: int,
    seed: int = 0,
    backend: str = "fast",
    n_parallel: int = 8,
    **env_kwargs,
) -> EvalResult:
    """Run ``episodes`` episodes with seeds ``seed, seed + 1, ...`` and summarise them.

    ``n_parallel`` envs are stepped in lockstep so that the policy acts on a
    batch; the episodes do not depend on it.

    The env uses the 10-action set so that trees repaired with the slow
    actions run unchanged; a 6-action policy simply never picks 6-9.
    """
    from .crowdnav import CrowdNavEnv

    if episodes < 1:
        raise InputError(f"episodes must be at least 1, got {episodes}")
    scenario = load_scenario(scenario)
    schema = load_schema("crowdnav")

    def make_env():
        return CrowdNavEnv(scenario=scenario, backend=backend, action_set=10, **env_kwargs)

    trajectories = run_episodes(
        policy.predict, make_env, n_episodes=episodes, seed=seed, n_parallel=n_parallel
    )
    layouts = [t.layout for t in trajectories]
    return EvalResult(trajectories, layouts, summarize(trajectories, schema))
