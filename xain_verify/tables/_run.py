"""Every policy on every world, on the same seeds; the summaries pooled over the worlds."""

from __future__ import annotations

import sys

__all__ = ["evaluate_worlds", "pooled", "worlds_of"]


def worlds_of(names) -> tuple:
    """The env class and the worlds of ``names`` (one task: the worlds of a suite share it).

    Raises
    ------
    InputError
        An unknown world, or worlds of different tasks.
    """
    from ..exceptions import InputError
    from ..sim import load_world

    pairs = [load_world(n) for n in names]
    env = pairs[0][0]
    if any(e is not env for e, _ in pairs):
        raise InputError("the worlds belong to different tasks", fix="evaluate them separately")
    return env, [w for _, w in pairs]


def evaluate_worlds(
    policies: dict, worlds, *, episodes: int, seed: int, backend: str, collision: str
) -> dict:
    """world name -> policy label -> :class:`~xain_verify.sim.evaluate.EvalResult`.

    Episode ``k`` of every run uses seed ``seed + k``: every policy meets the
    same episodes. A progress bar goes to stderr when it is a terminal.
    """
    from tqdm import tqdm

    from ..sim.evaluate import evaluate

    out: dict = {}
    with tqdm(total=len(worlds) * len(policies), unit="run", file=sys.stderr, disable=None) as bar:
        for s in worlds:
            out[s.name] = {}
            for label, policy in policies.items():
                bar.set_description(f"{s.name}: {label}")
                out[s.name][label] = evaluate(
                    policy,
                    scenario=s,
                    episodes=episodes,
                    seed=seed,
                    backend=backend,
                    collision=collision,
                )
                bar.update()
    return out


def pooled(results: dict, env) -> dict:
    """Policy label -> summary over the episodes of every world of ``results``."""
    from ..model import load_schema
    from ..sim.metrics import summarize

    labels = next(iter(results.values()))
    schema = load_schema(env.schema_name)
    out = {}
    for label in labels:
        trajs = [t for r in results.values() for t in r[label].trajectories]
        out[label] = summarize(trajs, schema) | env.task_summary(trajs)
    return out
