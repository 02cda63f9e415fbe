"""The world generator: time per world (p50, p99) by family, and env steps/s on generated worlds.

Part 1 generates ``--worlds`` worlds of every family (seeds 0..N-1, the
parser and the free-path check included) and reports the median, p99 and
maximum time per world, against loading a shipped scenario file of similar
size (``stage5`` and ``heldout2/posts``, read and parsed) in the same run.
The target is p99 <= 5 ms.

Part 2 is the training side: env steps per second of the 8-env vector env
(random, mostly-forward actions, resets included, as in training) on every
curriculum stage and on the generated sources (``gen/FAMILY``, a new world
at every reset), in the same run. Usage::

    python benchmarks/generate.py [--worlds 500] [--steps 4000] [--cpu-time]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from xain_verify.sim import curriculum, load_scenario
from xain_verify.sim._generate import FAMILIES, generate_world
from xain_verify.sim.vector import CrowdNavVectorEnv


def _percentiles(times: list[float]) -> str:
    t = 1e3 * np.asarray(times)
    return f"{np.median(t):>8.2f}{np.percentile(t, 99):>8.2f}{t.max():>8.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=500, help="worlds per family")
    parser.add_argument(
        "--steps", type=int, default=4000, help="env steps per world source (0: skip part 2)"
    )
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument(
        "--cpu-time", action="store_true", help="process CPU time instead of wall clock"
    )
    args = parser.parse_args()
    clock = time.process_time if args.cpu_time else time.perf_counter
    generate_world("pillars", 0)  # imports (scipy.ndimage, csgraph) out of the timings
    print(f"time per world (ms), {args.worlds} seeds, {'CPU' if args.cpu_time else 'wall'} clock")
    print(f"{'world':<22}{'p50':>8}{'p99':>8}{'max':>8}")
    for family in FAMILIES:
        times = []
        for seed in range(args.worlds):
            start = clock()
            generate_world(family, seed)
            times.append(clock() - start)
        print(f"{'gen/' + family:<22}{_percentiles(times)}")
    for name in ("stage5", "heldout2/posts"):
        times = []
        for _ in range(min(args.worlds, 200)):
            start = clock()
            load_scenario(name)
            times.append(clock() - start)
        print(f"{name + ' (file)':<22}{_percentiles(times)}")

    if args.steps:
        env_steps(args.steps, args.envs, clock)


def env_steps(steps: int, n_envs: int, clock) -> None:
    """Steps/s of the vector env on every stage and every generated source."""
    print(f"\nenv steps/s, {n_envs} vector envs, {steps} steps, resets included")
    actions = np.random.default_rng(0).choice(
        6, size=(steps // n_envs, n_envs), p=[0.2, 0.1, 0.4, 0.05, 0.2, 0.05]
    )
    for name in [*curriculum(), *(f"gen/{f}" for f in FAMILIES)]:
        vec = CrowdNavVectorEnv(n_envs, scenario=name)
        vec.reset(seed=0)
        resets = 0
        start = clock()
        for a in actions:
            _, _, term, trunc, _ = vec.step(a)
            resets += int(np.count_nonzero(term | trunc))
        rate = actions.size / (clock() - start)
        vec.close()
        print(f"{name:<22}{rate:>10.0f} steps/s  ({resets} resets)")


if __name__ == "__main__":
    main()
