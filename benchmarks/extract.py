"""VIPER against plain DAgger: tree size at equal reward (the VIPER paper's comparison).

Runs both methods on the expert's final curriculum stage over a range of leaf
budgets and prints, per budget, the best round's mean evaluation return,
success rate and node count; then, for a few reward levels, the smallest tree
of each method that reaches it. Usage::

    python benchmarks/extract.py trees/crowdnav/expert.zip --seeds 0,1,2 --json runs/viper_vs_dagger.json

With several seeds, each (method, budget) cell is extracted once per seed
(different rollout and evaluation episodes) and the table shows the mean and
the standard deviation of the best round's return.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time

import numpy as np

from xain_verify.extract import extract
from xain_verify.train import load_expert, stage_env_factory


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("expert")
    p.add_argument("--leaves", default="8,16,32,64,128,256", help="comma-separated leaf budgets")
    p.add_argument("--methods", default="viper,dagger")
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--eval-episodes", type=int, default=40)
    p.add_argument("--max-samples", type=int, default=60_000)
    p.add_argument("--stage", help="default: the expert's final stage")
    p.add_argument("--seeds", default="0", help="comma-separated extraction seeds")
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)
    expert = load_expert(args.expert)
    stage = args.stage or (expert.env.get("stages") or [None])[-1]
    make = stage_env_factory(expert.env, stage)
    rows = []
    seeds = [int(x) for x in args.seeds.split(",")]
    methods = args.methods.split(",")
    budgets = [int(x) for x in args.leaves.split(",")]
    for seed, leaves, method in itertools.product(seeds, budgets, methods):
        t0 = time.monotonic()
        res = extract(
            expert,
            [make],
            method=method,
            iterations=args.iterations,
            episodes=args.episodes,
            eval_episodes=args.eval_episodes,
            max_samples=args.max_samples,
            max_leaves=leaves,
            seed=seed,
        )
        best = res.best_evaluation
        row = {
            "seed": seed,
            "method": method,
            "max_leaves": leaves,
            "nodes": best["nodes"],
            "mean_return": round(best["eval_mean_return"], 3),
            "success_rate": best["eval_success_rate"],
            "agreement": round(best["eval_agreement"], 3),
            "best_iteration": res.best_iteration,
            "seconds": round(time.monotonic() - t0, 1),
        }
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    print(f"stage {stage}, expert {expert.sha256[:19]}, seeds {seeds}")
    # "nodes": the fitted trees' node counts (mean over seeds), not the leaf budget: CART
    # may stop below its max_leaves.
    print(
        f"{'max_leaves':>10} "
        + " ".join(f"{m + ' nodes':>12} {m + ' return':>16} {'success':>7}" for m in methods)
    )
    means, nodes = {}, {}
    for leaves in budgets:
        line = f"{leaves:>10} "
        for method in methods:
            cell = [r for r in rows if r["method"] == method and r["max_leaves"] == leaves]
            ret = np.array([r["mean_return"] for r in cell])
            suc = np.mean([r["success_rate"] for r in cell])
            means[method, leaves] = ret.mean()
            nodes[method, leaves] = np.mean([r["nodes"] for r in cell])
            sd = ret.std(ddof=1) if len(ret) > 1 else 0.0
            line += f"{nodes[method, leaves]:>12.0f} {ret.mean():>8.2f} +- {sd:<5.2f} {suc:>7.2f} "
        print(line)
    print("smallest leaf budget whose mean return reaches a level (fitted nodes, mean):")
    for level in (10.0, 12.5, 15.0):
        found = {m: next((b for b in budgets if means[m, b] >= level), None) for m in methods}
        print(
            f"  return >= {level:5.1f}: "
            + ", ".join(
                f"{m} none" if b is None else f"{m} max_leaves {b} ({nodes[m, b]:.0f} nodes)"
                for m, b in found.items()
            )
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            doc = {"stage": stage, "expert": expert.sha256, "seeds": seeds, "rows": rows}
            json.dump(doc, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
