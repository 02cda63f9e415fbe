"""From an expert file to a tree policy: stages, provenance and the held-out report.

The library form of ``xain-verify extract`` (which adds only the output checks,
the log file and writing the tree).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..exceptions import InputError
from ._viper import extract

__all__ = ["QUICK", "REPORT_SEED", "extract_expert"]

#: Settings of a quick run (``extract --quick``, a CI smoke test, well under a minute):
#: each is an upper bound on the requested value.
QUICK = {"iterations": 2, "episodes": 6, "eval_episodes": 6, "max_samples": 5_000}
#: Seeds of the held-out report's episodes (never used by extraction's own rollouts).
REPORT_SEED = 7_000_000


def extract_expert(
    expert,
    *,
    method: str = "mviper",
    stages=None,
    iterations: int = 10,
    episodes: int = 50,
    eval_episodes: int = 30,
    max_samples: int = 200_000,
    max_leaves: int | None = None,
    max_depth: int | None = None,
    seed: int = 0,
    quick: bool = False,
    report_on: str | None = None,
    report_episodes: int = 30,
    log: Callable[[str], None] | None = None,
    progress: bool = False,
    teacher: str = "expert",
):
    """Extract a tree policy from a PPO expert, with its provenance.

    Parameters
    ----------
    expert : Expert or path-like
        An :class:`~xain_verify.train.Expert`, or its file.
    method : {"mviper", "viper", "dagger"}, default="mviper"
    stages : list of str, optional
        Curriculum stages to roll out in; default every stage the expert was
        trained on for M-VIPER, the last one for VIPER and DAgger.
    iterations, episodes, eval_episodes, max_samples, max_leaves, max_depth, seed
        As for :func:`~xain_verify.extract.extract`.
    quick : bool, default=False
        Cap the first four at :data:`QUICK` (a smoke test).
    report_on : str, optional
        A held-out scenario: ``report_episodes`` episodes of the tree and of the
        expert there (seeds from :data:`REPORT_SEED`), recorded in the tree's
        provenance as ``heldout_report`` (summaries and agreement on the
        visited states).
    log : callable, optional
        Called with each line of the run's log.
    progress : bool, default=False
        Show progress bars.
    teacher : {"expert", "planner"}, default="expert"
        Who labels the visited states: the expert, or the privileged planner
        (:class:`~xain_verify.sim.planner.Planner`, from the teacher registry),
        which labels each state in its env; round 1 rolls out the expert either way.

    Returns
    -------
    TreePolicy
        Over the expert's schema; ``provenance`` holds the method, the
        expert's file name and hash, the stages, the parameters, every round
        (``iterations``; the selected one is ``best_iteration``, 1-based) and,
        with ``report_on``, the held-out report.

    Raises
    ------
    InputError
        An expert file that records no schema or env, an unknown stage or
        report scenario (before any work), or a bad parameter.
    """
    from ..model import from_sklearn, registered_schema
    from ..sim.metrics import summarize
    from ..sim.rollout import run_episodes
    from ..train import Expert, load_expert, stage_env_factory

    path = None
    if not isinstance(expert, Expert):
        path = Path(expert)
        expert = load_expert(path)
    where = path if path is not None else None
    if expert.schema is None:
        raise InputError(
            "the expert records no policy schema, so its tree cannot be written",
            path=where,
            where="expert.json:schema",
        )
    try:  # a name read from a file: registered names only, never a path
        schema = registered_schema(expert.schema)
    except InputError as exc:
        raise exc.located(path=where, where="expert.json:schema.name") from None
    env = expert.env
    if "id" not in env:
        raise InputError(
            "the expert records no env to roll out in", path=where, where="expert.json:env"
        )
    known = list(env.get("stages") or [])
    if stages:
        chosen = list(stages)
    elif method == "mviper":
        chosen = known or [None]
    else:
        chosen = known[-1:] or [None]
    factories = [stage_env_factory(env, s) for s in chosen]
    # Fail on a bad stage or report scenario now, not after minutes of extraction.
    for make in factories + ([stage_env_factory(env, report_on)] if report_on else []):
        make().close()
    params = {
        "iterations": iterations,
        "episodes": episodes,
        "eval_episodes": eval_episodes,
        "max_samples": max_samples,
    }
    if quick:
        params = {k: min(v, QUICK[k]) for k, v in params.items()}
    log = log or (lambda line: None)
    name = os.fspath(path) if path is not None else "the expert"
    if teacher not in ("expert", "planner"):
        raise InputError(f"unknown teacher {teacher!r}", fix="use 'expert' or 'planner'")
    labeller = None
    if teacher == "planner":
        from ..sim.planner import Planner

        labeller = Planner(schema=schema)
    log(
        f"extract {method} from {name} ({expert.sha256}) on stages {chosen}, labels by the {teacher}"
    )
    result = extract(
        expert,
        factories,
        teacher=labeller,
        method=method,
        max_leaves=max_leaves,
        max_depth=max_depth,
        seed=seed,
        log=log,
        progress=progress,
        **params,
    )
    provenance = {
        "method": method,
        "teacher": teacher,
        "expert": {"file": path.name if path is not None else None, "sha256": expert.sha256},
        "stages": chosen,
        "parameters": result.parameters,
        "data": result.data,
        "best_iteration": result.best_iteration,
        "iterations": result.iterations,
        "seconds": result.seconds,
    }
    policy = from_sklearn(result.tree, schema=schema, provenance=provenance)
    if report_on:
        make = stage_env_factory(env, report_on)
        n = report_episodes
        tree_eps = run_episodes(policy.predict, make, n_episodes=n, seed=REPORT_SEED, record=True)
        exp_eps = run_episodes(expert.predict, make, n_episodes=n, seed=REPORT_SEED, record=True)
        report = {"scenario": report_on, "episodes": n}
        for who, eps in (("tree", tree_eps), ("expert", exp_eps)):
            S = np.concatenate([ep.states for ep in eps if ep.length])
            report[who] = {
                **summarize(eps),
                "agreement_on_visited_states": float(
                    np.mean(policy.predict(S) == expert.predict(S))
                ),
                "visited_states": int(S.shape[0]),
            }
        policy = policy.replace(provenance={**policy.provenance, "heldout_report": report})
        log(f"held-out {report_on}: {json.dumps(report)}")
    return policy
