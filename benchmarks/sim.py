"""Steps per second of the CrowdNav env, pybullet backend vs fast backend.

Both backends run the same seeded action sequence in the same process, one
after the other, resets included (as in training); each figure is the best
of ``--repeats`` runs. The last column is the batched vector env
(``--envs`` sub-envs sensed in one call) on the fast backend. Usage::

    python benchmarks/sim.py [--scenario stage5] [--steps 3000] [--repeats 3] [--envs 8]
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


if __name__ == "__main__":
    main()
