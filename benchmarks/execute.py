"""Executor targets (issue 26): Ray against the local pool, in one run.

1. **Eval.** ``evaluate_worlds`` of the shipped ``xain.json`` on ``stage5``,
   ``--episodes`` (200) episodes, seeds 63000 up (trees/SEEDS.md), batches of
   10: in this process (one worker), in the local pool with 2 jobs, and on a
   local 2-node Ray cluster (``ray.cluster_utils.Cluster``, 1 CPU a node).
   Targets: Ray within 1.2x of the pool's time; 2 workers at least 1.8x one.
   The three results are asserted identical, bit for bit.
2. **Per-task overhead.** ``--tasks`` (200) empty batches (``execute.echo``)
   on the pool and on the cluster: wall time x workers / batches, the cost a
   batch pays beyond its episodes. Target: at most 20 ms.
3. **Sweep.** ``--examples`` (10,000) worlds drawn by simtest's ``worlds()``
   (hypothesis seed 0, random walled arenas) run on the cluster, every
   property: worlds per second of the run pass, and of the collect pass
   (hypothesis drawing the worlds, one process) apart.

Cluster start-up is timed apart (it is paid once per run, not per batch). The
machine is shared: the load average is printed before and after; with other
sessions keeping the cores busy a second worker gets little extra CPU, so the
speed-up figures are the lead's to re-measure on a quiet machine.

Usage::

    python benchmarks/execute.py [--episodes 200] [--tasks 200] [--examples 10000]
"""

from __future__ import annotations

import argparse
import json
import os
import time

from xain_verify.execute import Batch, Executor

TREE = "trees/crowdnav/xain.json"
SEED = 63_000


def _eval(executor, episodes: int):
    from xain_verify.tables import evaluate_worlds, worlds_of
    from xain_verify.train import load_policy

    env, worlds = worlds_of(["stage5"])
    policies = {"xain": load_policy(TREE, env=env)}
    t = time.perf_counter()
    out = evaluate_worlds(
        policies,
        worlds,
        episodes=episodes,
        seed=SEED,
        backend="fast",
        collision="footprint",
        executor=executor,
    )
    return time.perf_counter() - t, out


def _bits(results) -> str:
    from xain_verify.sim.tasks import encode_trajectories

    return json.dumps(
        {
            w: {k: encode_trajectories(r.trajectories) for k, r in by.items()}
            for w, by in results.items()
        }
    )


def _overhead(executor, n: int, workers: int) -> float:
    batches = [Batch({"value": k}) for k in range(n)]
    executor.map("execute.echo", batches[:workers])  # workers started
    t = time.perf_counter()
    executor.map("execute.echo", batches)
    return (time.perf_counter() - t) * workers / n


def _sweep(executor, examples: int) -> tuple[float, float, int]:
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    from xain_verify.simtest._search import _run_all
    from xain_verify.simtest.strategies import worlds
    from xain_verify.train import load_policy, policy_data

    seen = []

    @settings(
        max_examples=examples,
        database=None,
        phases=[Phase.generate],
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @hseed(0)
    @given(worlds())
    def collect(w):
        seen.append(w)

    t = time.perf_counter()
    collect()
    drawn = list(dict.fromkeys(seen))
    t_collect = time.perf_counter() - t
    policy = load_policy(TREE)
    names = ["no-collision", "no-freeze", "not-stuck", "no-oscillation", "reaches-goal"]
    t = time.perf_counter()
    results = _run_all(
        policy, policy_data(policy), drawn, names, "fast", executor, 1, False, None, False
    )
    t_run = time.perf_counter() - t
    assert len(results) == len(drawn)
    return t_collect, t_run, len(drawn)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--examples", type=int, default=10_000)
    args = parser.parse_args()
    print(__doc__.split("\n\n")[0])
    print(f"load average before: {os.getloadavg()}")
    times = {}
    with Executor(progress=False) as here:
        times["one worker (this process)"], one = _eval(here, args.episodes)
    with Executor(jobs=2, progress=False) as pool:
        times["local pool, 2 jobs"], two = _eval(pool, args.episodes)
        pool_overhead = _overhead(pool, args.tasks, 2)
    from xain_verify.execute._ray import local_cluster

    t = time.perf_counter()
    cluster = local_cluster(nodes=2)
    start = time.perf_counter() - t
    try:
        with Executor("ray", address=cluster.address, progress=False) as ray_ex:
            ray_ex.map("execute.echo", [Batch({"value": k}) for k in range(2)])  # workers up
            times["Ray, 2 nodes x 1 CPU"], on_ray = _eval(ray_ex, args.episodes)
            ray_overhead = _overhead(ray_ex, args.tasks, 2)
            sweep = _sweep(ray_ex, args.examples) if args.examples else None
    finally:
        import ray

        ray.shutdown()
        cluster.shutdown()
    assert _bits(one) == _bits(two) == _bits(on_ray), "results differ between backends"
    print(f"\n1. eval, {args.episodes} episodes of {TREE} on stage5 (identical on all three):")
    for k, v in times.items():
        print(f"   {k:28s} {v:8.1f} s  ({args.episodes / v:.2f} episodes/s)")
    base, pool_t, ray_t = times.values()
    print(f"   Ray / pool time:             {ray_t / pool_t:.2f}  (target <= 1.2)")
    print(f"   speed-up, pool 2 jobs:       {base / pool_t:.2f}x (target >= 1.8)")
    print(f"   speed-up, Ray 2 nodes:       {base / ray_t:.2f}x (target >= 1.8)")
    print(f"   Ray cluster start-up:        {start:.1f} s (once per run, not timed above)")
    print(f"\n2. per-batch overhead, {args.tasks} empty batches, 2 workers:")
    print(
        f"   local pool {pool_overhead * 1e3:6.1f} ms, Ray {ray_overhead * 1e3:6.1f} ms (target <= 20)"
    )
    if sweep is not None:
        t_collect, t_run, n = sweep
        print(f"\n3. simtest sweep on the cluster: {n} drawn worlds, every property")
        print(f"   run pass: {t_run:.1f} s, {n / t_run:.1f} worlds/s")
        print(
            f"   collect pass (hypothesis, one process): {t_collect:.1f} s, {n / t_collect:.1f} worlds/s"
        )
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
