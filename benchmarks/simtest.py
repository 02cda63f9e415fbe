"""simtest targets: episodes per second with --jobs 2 vs --jobs 1, and shrinking in the U-trap.

1. **Parallel episodes.** The worlds of one collect pass (``scenario_worlds("utrap")``,
   seed 0) are run as episodes of the shipped M-VIPER tree with ``jobs=1``
   (in process) and ``jobs=2`` (a process pool, its start-up included), in the
   same process, alternating, best of ``--repeats``. Target: ratio >= 1.8.
   The machine is shared: the 1-minute load average is printed before and
   after, and the CPU seconds of each run (this process and its workers). With
   the kernel's autogroup scheduling, all processes of one session share one
   session's CPU share, so while other sessions keep the cores busy a second
   worker gets no extra CPU and the ratio stays near 1: compare the CPU seconds
   (the work does not grow with J) and measure the ratio on an idle machine.
2. **Shrinking.** ``search`` on the held-out U-trap (``sim/scenarios/heldout/utrap.toml``,
   a property search, i.e. evaluation: nothing is tuned on it) with the
   property ``reaches-goal``: the obstacles of the first failing world and of
   the shrunk one, the episodes and the seconds. Target: at most 3 obstacles
   within 120 s. Hypothesis tries the simplest world first, so in the U-trap the
   first failure is often already the three walls; ``no-oscillation`` in random
   cluttered arenas (``worlds(obstacles=(2, 8))``) shows the shrinker's work.

Usage::

    python benchmarks/simtest.py [--examples 24] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import time

from xain_verify.simtest import search
from xain_verify.simtest._search import _run_all
from xain_verify.simtest.strategies import scenario_worlds, worlds
from xain_verify.train import load_policy, policy_data

TREE = "trees/crowdnav/mviper.json"


def _collect(strategy, examples: int, seed: int):
    """The worlds of one collect pass (what ``search`` runs in parallel)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    seen = []

    @settings(
        max_examples=examples,
        database=None,
        phases=[Phase.generate],
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @hseed(seed)
    @given(strategy)
    def collect(world):
        seen.append(world)

    collect()
    return list(dict.fromkeys(seen))


def parallel(policy, examples: int, repeats: int) -> None:
    world_list = _collect(scenario_worlds("utrap"), examples, seed=0)
    names = ["reaches-goal"]
    best = {1: 0.0, 2: 0.0}
    cpu = {1: 0.0, 2: 0.0}
    load = os.getloadavg()[0]
    results = {}
    for _ in range(repeats):
        for jobs in (1, 2):
            t, c = time.perf_counter(), os.times()
            data = policy_data(policy)
            results[jobs] = _run_all(
                policy, data, world_list, names, "fast", None, jobs, False, None, False
            )
            rate = len(world_list) / (time.perf_counter() - t)
            if rate > best[jobs]:
                d = os.times()
                best[jobs] = rate
                cpu[jobs] = d.user + d.children_user - c.user - c.children_user
    assert results[1] == results[2], "results depend on --jobs"
    ratio = best[2] / best[1]
    print(f"parallel episodes ({len(world_list)} U-trap worlds, best of {repeats}):")
    print(f"  --jobs 1: {best[1]:.2f} episodes/s ({cpu[1]:.1f} CPU s)")
    print(f"  --jobs 2: {best[2]:.2f} episodes/s ({cpu[2]:.1f} CPU s)")
    print(f"  ratio {ratio:.2f} (target >= 1.8): {'met' if ratio >= 1.8 else 'NOT met'}")
    print(f"  load average before {load:.2f}, after {os.getloadavg()[0]:.2f} (2 cores)")


def shrinking(policy, label, strategy, examples: int, prop: str) -> None:
    t = time.perf_counter()
    r = search(policy, strategy, properties=[prop], examples=examples, seed=0)
    dt = time.perf_counter() - t
    if r.world is None:
        print(f"{label}: no failure of {prop} in {r.examples} worlds ({dt:.1f} s)")
        return
    ok = r.world.n_obstacles <= 3 and dt <= 120
    print(
        f"{label}: {prop} fails in {r.failing[prop]} of {r.examples} worlds; first failure "
        f"{r.first_world.n_obstacles} obstacles, {r.first_world.n_pedestrians} pedestrians; "
        f"shrunk to {r.world.n_obstacles} obstacles, {r.world.n_pedestrians} pedestrians in "
        f"{r.shrink_episodes} shrink episodes; {dt:.1f} s in all "
        f"(collect {r.time_s['collect']:.1f}, run {r.time_s['run']:.1f}, "
        f"shrink {r.time_s['shrink']:.1f})" + (f"; target {'met' if ok else 'NOT met'}")
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=24, help="worlds per run (default 24)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per --jobs (default 2)")
    args = parser.parse_args()
    policy = load_policy(TREE)
    parallel(policy, args.examples, args.repeats)
    shrinking(policy, "U-trap", scenario_worlds("utrap"), args.examples, "reaches-goal")
    shrinking(
        policy,
        "random arenas",
        worlds(obstacles=(2, 8), pedestrians=(0, 2), max_steps=300),
        args.examples,
        "no-oscillation",
    )


if __name__ == "__main__":
    main()
