"""VIPER, M-VIPER and DAgger: imitation of an expert by a CART decision tree.

Round 1 rolls out the expert; each later round rolls out the current tree and
has the expert relabel every visited state (DAgger). All states are kept. VIPER
then resamples the aggregate with weights

    l(s) = max_a log pi(a|s) - min_a log pi(a|s),

the gap between the best and the worst action under the PPO policy (Bastani et
al. 2018 with Q(s, a) = log pi(a|s)), so that states where the choice matters
dominate the fit; DAgger fits on the aggregate unweighted. M-VIPER (XAI-N) draws
its rollouts from every curriculum stage instead of one. Each round's tree is
evaluated on fixed seeds and the one with the highest mean return is kept.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._limits import MAX_DEPTH
from ..exceptions import InputError
from ..sim.metrics import summarize
from ..sim.rollout import run_episodes

__all__ = ["METHODS", "ExtractionResult", "extract", "resample", "viper_weights"]

METHODS = ("viper", "mviper", "dagger")


def viper_weights(log_probs: np.ndarray) -> np.ndarray:
    """VIPER's state weights ``max_a log pi(a|s) - min_a log pi(a|s)`` (n,), never negative."""
    log_probs = np.asarray(log_probs, dtype=np.float64)
    if log_probs.ndim != 2:
        raise ValueError(
            f"expected log-probabilities of shape (n, n_actions), got {log_probs.shape}"
        )
    return log_probs.max(axis=1) - log_probs.min(axis=1)


def resample(weights: np.ndarray, n: int, *, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` states drawn with replacement, with probability proportional to ``weights``.

    All-zero weights (an expert indifferent everywhere) fall back to uniform.
    """
    weights = np.asarray(weights, dtype=np.float64)
    total = weights.sum()
    p = weights / total if total > 0 else None
    return rng.choice(weights.shape[0], size=n, replace=True, p=p)


@dataclass
class ExtractionResult:
    """The outcome of :func:`extract`.

    Attributes
    ----------
    tree : sklearn.tree.DecisionTreeClassifier
        The best round's tree.
    best_iteration : int
        1-based round that produced it.
    iterations : list of dict
        Per round: states collected, dataset size, samples fitted, tree size,
        evaluation return / success / agreement with the expert.
    parameters : dict
        The arguments of the run (plain JSON).
    data : dict
        Final sizes: total states, samples per fit.
    seconds : float
    """

    tree: object
    best_iteration: int
    iterations: list[dict]
    parameters: dict
    data: dict
    seconds: float = 0.0
    best_evaluation: dict = field(default_factory=dict)


def _fit(X, y, *, max_leaves, max_depth, seed):
    from sklearn.tree import DecisionTreeClassifier

    if max_depth is None:
        max_depth = MAX_DEPTH  # a deeper tree could not be written
    # Entropy splits: better than gini for VIPER on SB3 experts (REFERENCE.md).
    clf = DecisionTreeClassifier(
        criterion="entropy", max_leaf_nodes=max_leaves, max_depth=max_depth, random_state=seed
    )
    return clf.fit(X, y)


def _rollouts(policy, factories, *, n_episodes, seed, n_parallel, labeller=None):
    """``n_episodes`` split as evenly as possible over the stage factories."""
    episodes = []
    k = len(factories)
    for j, make in enumerate(factories):
        n = n_episodes // k + (1 if j < n_episodes % k else 0)
        if n:
            episodes += run_episodes(
                policy,
                make,
                n_episodes=n,
                seed=seed + 10_000 * j,
                n_parallel=n_parallel,
                record=True,
                labeller=labeller,
            )
    return episodes


def extract(
    expert,
    factories: Sequence[Callable[[], object]],
    *,
    method: str = "viper",
    iterations: int = 10,
    episodes: int = 20,
    eval_episodes: int = 20,
    max_samples: int = 100_000,
    max_leaves: int | None = None,
    max_depth: int | None = None,
    seed: int = 0,
    n_parallel: int = 8,
    log: Callable[[str], None] | None = None,
    progress: bool = False,
    teacher=None,
) -> ExtractionResult:
    """Extract a decision tree from ``expert`` with VIPER, M-VIPER or DAgger.

    Parameters
    ----------
    expert : object
        ``predict(obs) -> actions`` and ``log_probs(obs) -> (n, n_actions)``,
        e.g. :class:`~xain_verify.train.Expert`.
    factories : sequence of callables
        Env factories: one per curriculum stage for ``mviper``, one (the target
        task) for ``viper`` and ``dagger``. Rollouts and evaluations are split
        evenly over them.
    method : {"viper", "mviper", "dagger"}
    iterations : int
        DAgger rounds (round 1 rolls out the expert).
    episodes : int
        Rollout episodes per round.
    eval_episodes : int
        Evaluation episodes per round's tree (the same seeds every round).
    max_samples : int
        States drawn (with replacement) for each fit; VIPER and M-VIPER only.
    max_leaves, max_depth : int, optional
        CART size limit (at most one). The depth is capped at
        :data:`~xain_verify._limits.MAX_DEPTH` in any case, the deepest
        tree a tree file may hold.
    seed : int
    n_parallel : int
        Envs stepped in lockstep per rollout.
    log : callable, optional
        Receives one line per round (print it with ``tqdm.write`` when ``progress`` is on).
    progress : bool
        Show a progress bar on stderr: one step per rollout, fit and evaluation of a round.
    teacher : object, optional
        A privileged labeller (``log_probs(env)``, e.g.
        :class:`~xain_verify.sim.planner.Planner`) in place of the expert's
        labels: every visited state is labelled in its env as the rollouts
        go, and VIPER's weights come from its log-probabilities. Round 1
        still rolls out the expert; agreement is measured against the teacher.
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}", fix=f"use one of {', '.join(METHODS)}")
    if max_leaves is not None and max_depth is not None:
        raise InputError("give --max-leaves or --max-depth, not both")
    if iterations < 1 or episodes < 1 or eval_episodes < 1 or max_samples < 1:
        raise InputError("iterations, episodes, eval episodes and max samples must be at least 1")
    if max_leaves is not None and max_leaves < 2:
        raise InputError(f"max_leaves must be at least 2, got {max_leaves}")
    if max_depth is not None and not 1 <= max_depth <= MAX_DEPTH:
        raise InputError(f"max_depth must be in 1..{MAX_DEPTH}, got {max_depth}")
    if not factories:
        raise InputError("no environments to roll out in")
    from tqdm import tqdm

    log = log or (lambda line: None)
    labeller = None if teacher is None else teacher.log_probs
    started = time.monotonic()
    rng = np.random.default_rng(seed)
    states: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    weights: list[np.ndarray] = []
    history: list[dict] = []
    best = None
    tree = None
    eval_seed = 5_000_000 + seed
    bar = tqdm(total=3 * iterations, unit="step", disable=not progress, dynamic_ncols=True)
    try:
        for it in range(1, iterations + 1):
            actor = expert.predict if tree is None else tree.predict
            bar.set_description(f"{method} round {it}/{iterations}: rollouts")
            roll = _rollouts(
                actor,
                factories,
                n_episodes=episodes,
                seed=1_000 * it + 100_000 * seed,
                n_parallel=n_parallel,
                labeller=labeller,
            )
            S = np.concatenate([ep.states for ep in roll if ep.length])
            if labeller is None:
                logp = expert.log_probs(S)
            else:
                logp = np.concatenate([ep.labels for ep in roll if ep.length])
            states.append(S)
            labels.append(logp.argmax(axis=1))
            weights.append(viper_weights(logp))
            bar.update()
            bar.set_description(f"{method} round {it}/{iterations}: fit")
            X, y = np.concatenate(states), np.concatenate(labels)
            if method == "dagger":
                Xf, yf = X, y
            else:
                idx = resample(np.concatenate(weights), max_samples, rng=rng)
                Xf, yf = X[idx], y[idx]
            tree = _fit(Xf, yf, max_leaves=max_leaves, max_depth=max_depth, seed=seed)
            bar.update()
            bar.set_description(f"{method} round {it}/{iterations}: evaluation")
            ev = _rollouts(
                tree.predict,
                factories,
                n_episodes=eval_episodes,
                seed=eval_seed,
                n_parallel=n_parallel,
                labeller=labeller,
            )
            summary = summarize(ev)
            visited = np.concatenate([ep.states for ep in ev if ep.length])
            if labeller is None:
                wanted = expert.predict(visited)
            else:
                wanted = np.concatenate([ep.labels for ep in ev if ep.length]).argmax(axis=1)
            agreement = float(np.mean(tree.predict(visited) == wanted))
            record = {
                "iteration": it,
                "rollout_policy": "expert" if it == 1 else "tree",
                "rollout_return": summarize(roll)["mean_return"],
                "states_collected": int(S.shape[0]),
                "dataset_size": int(X.shape[0]),
                "samples_fitted": int(Xf.shape[0]),
                "nodes": int(tree.tree_.node_count),
                "leaves": int(tree.get_n_leaves()),
                "depth": int(tree.get_depth()),
                "eval_mean_return": summary["mean_return"],
                "eval_success_rate": summary["success_rate"],
                "eval_mean_length": summary["mean_length"],
                "eval_events": summary["events"],
                "eval_agreement": agreement,
                "seconds": round(time.monotonic() - started, 1),
            }
            bar.update()
            history.append(record)
            log(
                f"[{record['seconds']:6.0f}s] {method} round {it}: {record['dataset_size']} states, "
                f"tree {record['nodes']} nodes, eval return {summary['mean_return']:.2f} "
                f"success {summary['success_rate']:.2f} agreement {agreement:.3f} {summary['events']}"
            )
            key = (summary["mean_return"], -record["nodes"])
            if best is None or key > best[0]:
                best = (key, it, tree, record)
    finally:
        bar.close()
    _, best_it, best_tree, best_record = best
    return ExtractionResult(
        tree=best_tree,
        best_iteration=best_it,
        iterations=history,
        parameters={
            "method": method,
            "iterations": iterations,
            "episodes": episodes,
            "eval_episodes": eval_episodes,
            "max_samples": max_samples if method != "dagger" else None,
            "max_leaves": max_leaves,
            "max_depth": max_depth,
            "criterion": "entropy",
            "seed": seed,
            "weights": "max_a log pi - min_a log pi" if method != "dagger" else "uniform",
            "selection": "highest mean evaluation return (ties: fewer nodes)",
            "teacher": "expert" if teacher is None else type(teacher).__name__.lower(),
        },
        data={
            "states_total": int(sum(s.shape[0] for s in states)),
            "samples_per_fit": int(max_samples) if method != "dagger" else None,
        },
        seconds=round(time.monotonic() - started, 1),
        best_evaluation=best_record,
    )
