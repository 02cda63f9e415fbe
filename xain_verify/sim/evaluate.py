"""Evaluate policies in a world: trajectories, the Table-I summary and the task's own.

Nothing here names a task or a schema: the world (a CrowdNav scenario or a
warehouse stage, :func:`~xain_verify.sim.load_world`) picks the env, the env
its schema, its baseline controller and its own metrics.

Every policy kind (a tree, an expert, the built-in baseline) is used through
one small protocol, :class:`Policy`: ``predict(obs_batch) -> actions``, and
rolled out through the one rollout path, :func:`~xain_verify.sim.rollout.run_episodes`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .._limits import MAX_EVAL_EPISODES
from ..exceptions import InputError
from .metrics import Trajectory, summarize
from .rollout import run_episodes

__all__ = [
    "EvalResult",
    "Policy",
    "check_policy",
    "eval_result",
    "evaluate",
    "rollouts",
]

#: The most episodes one evaluation runs (per scenario and policy).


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


def policy_schema(policy) -> str | None:
    """The name of the schema a policy speaks (a tree's, an expert's, a controller's)."""
    schema = getattr(policy, "schema", None)
    return getattr(schema, "name", schema)


def check_policy(policy, env) -> None:
    """Refuse a policy whose schema is not the env's.

    Another shipped schema is refused even when laid out alike (``warehouse``
    and ``crowdnav`` are: their goals differ). A tree over a schema file of its
    own (not shipped) runs if its features and actions are the env schema's, in order.
    """
    from ..model import available_schemas, load_schema

    theirs, ours = getattr(policy, "schema", None), env.schema_name
    name = policy_schema(policy)
    if name in (None, ours):
        return
    sim = load_schema(ours)
    if (
        name not in available_schemas()
        and hasattr(theirs, "feature_names")
        and (theirs.feature_names, theirs.action_names) == (sim.feature_names, sim.action_names)
    ):
        return
    raise InputError(
        f"the policy speaks schema {policy_schema(policy)!r}; this world's env "
        f"({env.__name__}) speaks {ours!r}",
        fix="evaluate it in a world of its own task",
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

    ``scenario`` names the world (:func:`~xain_verify.sim.load_world`: a
    CrowdNav scenario or a warehouse stage), which picks the env; the policy
    must speak its schema. ``n_parallel`` envs are stepped in lockstep so that
    the policy acts on a batch; the episodes do not depend on it. The summary
    is Table I's (:func:`~xain_verify.sim.metrics.summarize`) plus the task's
    own keys (``env.task_summary``, e.g. the warehouse's blocking).

    The env uses the 10-action set so that trees repaired with the slow
    actions run unchanged; a 6-action policy simply never picks 6-9.

    Examples
    --------
    >>> from xain_verify import TreePolicy
    >>> from xain_verify.sim.evaluate import evaluate
    >>> tree = TreePolicy.load("trees/crowdnav/xain.json")
    >>> result = evaluate(tree, scenario="stage1", episodes=2, seed=10_000)
    >>> len(result.trajectories), result.summary["episodes"]
    (2, 2)
    >>> sorted(k for k in result.summary if k.endswith("_pct"))[:3]
    ['crash_pct', 'dither_pct', 'freeze_pct']
    """
    trajectories = rollouts(
        policy,
        scenario=scenario,
        episodes=episodes,
        seed=seed,
        backend=backend,
        n_parallel=n_parallel,
        **env_kwargs,
    )
    return eval_result(trajectories, scenario)


def rollouts(
    policy: Policy,
    *,
    scenario,
    episodes: int,
    seed: int = 0,
    backend: str = "fast",
    n_parallel: int = 8,
    record: bool = False,
    **env_kwargs,
) -> list[Trajectory]:
    """The trajectories of :func:`evaluate` (episode ``k`` reset with seed ``seed + k``).

    One batch of the executor's ``sim.episodes`` task: the episodes of seeds
    ``seed..seed + episodes - 1`` are the same whether they run in one call or
    in batches of consecutive seeds.
    """
    from . import load_world

    if (
        isinstance(episodes, bool)
        or not isinstance(episodes, int)
        or not 1 <= episodes <= MAX_EVAL_EPISODES
    ):
        raise InputError(f"episodes must be an integer in 1..{MAX_EVAL_EPISODES}, got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    env, world = load_world(scenario)
    check_policy(policy, env)

    def make_env():
        return env(**{env.world_key: world}, backend=backend, action_set=10, **env_kwargs)

    return run_episodes(
        policy.predict,
        make_env,
        n_episodes=episodes,
        seed=seed,
        n_parallel=n_parallel,
        record=record,
    )


def eval_result(trajectories: list[Trajectory], scenario) -> EvalResult:
    """The :class:`EvalResult` of trajectories in a world: their layouts and summary."""
    from ..model import load_schema
    from . import load_world

    env, _ = load_world(scenario)
    schema = load_schema(env.schema_name)
    layouts = [t.layout for t in trajectories]
    summary = summarize(trajectories, schema) | env.task_summary(trajectories)
    return EvalResult(trajectories, layouts, summary)
