"""Steps per second of the CrowdNav env, pybullet backend vs fast backend; evaluation speed.

Both backends run the same seeded action sequence in the same process, one
after the other, resets included (as in training); each figure is the best
of ``--repeats`` runs. The last column is the batched vector env
(``--envs`` sub-envs sensed in one call) on the fast backend.

Then the evaluation path (``xain_verify.sim.evaluate``, the one rollout
path): episodes per second of the shipped M-VIPER tree with one env against
``--envs`` envs stepped in lockstep (same episodes), and the expert's
batch inference time with torch's default intra-op threads against one
thread (what ``eval`` uses). Usage::

    python benchmarks/sim.py [--scenario stage5] [--steps 3000] [--repeats 3] [--envs 8]
                             [--eval-episodes 16]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from xain_verify.sim import CrowdNavEnv
from xain_verify.sim.vector import CrowdNavVectorEnv


def steps_per_second(
    scenario: str, backend: str, actions: np.ndarray, repeats: int, clock: Callable[[], float]
) -> float:
    """Best of ``repeats`` runs: the machine may be shared, and the best run is the least disturbed."""
    env = CrowdNavEnv(scenario=scenario, backend=backend)
    best = 0.0
    for _ in range(repeats):
        env.reset(seed=0)
        start = clock()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(int(a))
            if terminated or truncated:
                env.reset()
        best = max(best, len(actions) / (clock() - start))
    env.close()
    return best


def vector_steps_per_second(
    scenario: str, n_envs: int, actions: np.ndarray, repeats: int, clock: Callable[[], float]
) -> float:
    """Env-steps per second of :class:`CrowdNavVectorEnv` (fast backend, ``n_envs`` per call)."""
    vec = CrowdNavVectorEnv(n_envs, scenario=scenario)
    batches = actions[: len(actions) // n_envs * n_envs].reshape(-1, n_envs)
    best = 0.0
    for _ in range(repeats):
        vec.reset(seed=0)
        start = clock()
        for a in batches:
            vec.step(a)
        best = max(best, batches.size / (clock() - start))
    vec.close()
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--scenario", action="append", help="repeatable; default: all stages and heldout_plus"
    )
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--envs", type=int, default=8, help="sub-envs of the vector path")
    parser.add_argument(
        "--cpu-time", action="store_true", help="time with process CPU time instead of wall clock"
    )
    parser.add_argument(
        "--eval-episodes", type=int, default=16, help="episodes of the evaluation figures (0: skip)"
    )
    args = parser.parse_args()
    # CPU time factors out other processes on a busy machine.
    clock = time.process_time if args.cpu_time else time.perf_counter
    scenarios = args.scenario or ["stage1", "stage3", "stage5", "heldout_plus"]
    # Mostly forward, so that episodes last a while as they do under a trained policy.
    actions = np.random.default_rng(0).choice(
        6, size=args.steps, p=[0.2, 0.1, 0.4, 0.05, 0.2, 0.05]
    )
    vec_title = f"fast x{args.envs} env-steps/s"
    print(
        f"{'scenario':<14}{'pybullet steps/s':>18}{'fast steps/s':>14}{'ratio':>8}{vec_title:>26}"
    )
    for name in scenarios:
        slow = steps_per_second(name, "pybullet", actions, args.repeats, clock)
        fast = steps_per_second(name, "fast", actions, args.repeats, clock)
        vec = vector_steps_per_second(name, args.envs, actions, args.repeats, clock)
        print(f"{name:<14}{slow:>18.0f}{fast:>14.0f}{fast / slow:>8.1f}{vec:>26.0f}")
    if args.eval_episodes:
        evaluation(args.eval_episodes, args.envs, args.repeats, clock)


def evaluation(episodes: int, n_envs: int, repeats: int, clock: Callable[[], float]) -> None:
    """Episodes/s of ``evaluate`` with 1 and ``n_envs`` envs; expert batch time by torch threads."""
    from xain_verify.sim.evaluate import evaluate
    from xain_verify.train import load_policy

    tree = load_policy("trees/crowdnav/mviper.json")
    rates = {}
    for n in (1, n_envs):
        best = 0.0
        for _ in range(repeats):
            start = clock()
            evaluate(tree, scenario="stage5", episodes=episodes, seed=0, n_parallel=n)
            best = max(best, episodes / (clock() - start))
        rates[n] = best
    print(
        f"\nevaluate, M-VIPER tree on stage5, {episodes} episodes: {rates[1]:.2f} episodes/s "
        f"with 1 env, {rates[n_envs]:.2f} with {n_envs} ({rates[n_envs] / rates[1]:.1f}x)"
    )
    try:
        import torch

        from xain_verify.train import load_expert
    except ImportError:
        print("expert inference: skipped (needs the train extra)")
        return
    expert = load_expert("trees/crowdnav/expert.zip")
    batch = np.zeros((n_envs, 213), np.float32)
    times = {}
    for threads in (torch.get_num_threads(), 1):
        torch.set_num_threads(threads)
        expert.predict(batch)
        best = np.inf
        for _ in range(repeats):
            start = clock()
            for _ in range(200):
                expert.predict(batch)
            best = min(best, (clock() - start) / 200)
        times[threads] = best
    default = max(times)
    print(
        f"expert predict, batch of {n_envs}: {1e3 * times[default]:.2f} ms with "
        f"{default} torch threads, {1e3 * times[1]:.2f} ms with 1 "
        f"({times[default] / times[1]:.1f}x)"
    )


if __name__ == "__main__":
    main()
