"""VIPER against plain DAgger: tree size at equal reward (the VIPER paper's comparison).

Runs both methods on the expert's final curriculum stage over a range of leaf
budgets and prints, per budget, the best round's mean evaluation return,
success rate and node count; then, for a few reward levels, the smallest tree
of each method that reaches it. Usage::

    python benchmarks/extract.py trees/crowdnav/expert.zip --json runs/viper_vs_dagger.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time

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
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)
    expert = load_expert(args.expert)
    stage = args.stage or (expert.env.get("stages") or [None])[-1]
    make = stage_env_factory(expert.env, stage)
    rows = []
    for leaves in [int(x) for x in args.leaves.split(",")]:
        for method in args.methods.split(","):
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
                seed=args.seed,
            )
            best = res.best_evaluation
            row = {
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
    print(f"stage {stage}, expert {expert.sha256[:19]}")
    print(f"{'method':7} {'leaves':>6} {'nodes':>5} {'return':>7} {'success':>7} {'agree':>6}")
    for r in rows:
        print(
            f"{r['method']:7} {r['max_leaves']:>6} {r['nodes']:>5} {r['mean_return']:>7.2f} "
            f"{r['success_rate']:>7.2f} {r['agreement']:>6.3f}"
        )
    print("smallest tree reaching a mean return:")
    for level in (10.0, 15.0, 18.0):
        sizes = {}
        for method in args.methods.split(","):
            ok = [r["nodes"] for r in rows if r["method"] == method and r["mean_return"] >= level]
            sizes[method] = min(ok) if ok else None
        print(f"  return >= {level:5.1f}: " + ", ".join(f"{m} {n}" for m, n in sizes.items()))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"stage": stage, "expert": expert.sha256, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
