"""The privileged planner: success on the training worlds, and time per step with the p99.

Runs the planner (it drives: ``run_episodes(None, labeller=planner.log_probs)``)
for ``--episodes`` episodes (seeds ``--seed`` ..) on every curriculum stage
and every generated source (``gen/FAMILY``), with the reactive baseline on
the same episodes for comparison, and reports success / crash / timeout.
Then the time of one planner step (scores for the 6 actions: the 36 action
pairs, collision checks, pedestrians) with p50 and p99, the time of the
per-episode cost-to-go field, and the baseline's time per observation, all
in the same run. Held-out worlds are left out (``--scenario`` adds any).
Usage::

    python benchmarks/planner.py [--episodes 30] [--seed 0] [--scenario NAME ...] [--cpu-time]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from xain_verify.sim import CrowdNavEnv, curriculum
from xain_verify.sim._generate import FAMILIES
from xain_verify.sim.metrics import summarize
from xain_verify.sim.planner import Planner
from xain_verify.sim.rollout import run_episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario", action="append", help="worlds (default: stages and gen/*)")
    parser.add_argument("--cpu-time", action="store_true")
    args = parser.parse_args()
    clock = time.process_time if args.cpu_time else time.perf_counter
    worlds = args.scenario or [*curriculum(), *(f"gen/{f}" for f in FAMILIES)]
    planner = Planner()
    step_times: list[float] = []
    field_times: list[float] = []

    def timed(env):
        base = env.unwrapped
        if planner._cache is None or planner._cache[0] is not base.layout:
            start = clock()
            planner.field(base.layout, base.arena)
            field_times.append(clock() - start)
        start = clock()
        out = planner.log_probs(env)
        step_times.append(clock() - start)
        return out

    print(f"{args.episodes} episodes per world, seeds {args.seed}..{args.seed + args.episodes - 1}")
    print(
        f"{'world':<16}{'planner success/crash/timeout':>32}{'baseline success/crash/timeout':>34}"
    )
    pooled = {"planner": [], "baseline": []}
    baseline = CrowdNavEnv.baseline()
    for name in worlds:

        def make(name=name):
            return CrowdNavEnv(scenario=name)

        row = []
        for who in ("planner", "baseline"):
            if who == "planner":
                eps = run_episodes(
                    None, make, n_episodes=args.episodes, seed=args.seed, n_parallel=1,
                    labeller=timed,
                )  # fmt: skip
            else:
                eps = run_episodes(baseline.predict, make, n_episodes=args.episodes, seed=args.seed)
            pooled[who] += eps
            s = summarize(eps)
            ev = s["events"]
            row.append(
                f"{s['success_rate']:>8.0%} {ev.get('collision', 0) / len(eps):>6.0%} "
                f"{ev.get('timeout', 0) / len(eps):>6.0%}"
            )
        print(f"{name:<16}{row[0]:>32}{row[1]:>34}")
    for who, eps in pooled.items():
        print(f"pooled {who}: success {summarize(eps)['success_rate']:.1%} of {len(eps)}")
    t = 1e3 * np.asarray(step_times)
    f = 1e3 * np.asarray(field_times)
    obs = np.zeros((1, 213), np.float32)
    start = clock()
    for _ in range(2000):
        baseline.predict(obs)
    base_ms = 1e3 * (clock() - start) / 2000
    print(
        f"\nplanner step: p50 {np.median(t):.2f} ms, p99 {np.percentile(t, 99):.2f} ms, "
        f"max {t.max():.2f} ms over {len(t)} steps; cost-to-go field per episode: "
        f"p50 {np.median(f):.1f} ms, p99 {np.percentile(f, 99):.1f} ms ({len(f)} episodes); "
        f"baseline predict {base_ms:.3f} ms per observation ({np.median(t) / base_ms:.0f}x)"
    )


if __name__ == "__main__":
    main()
