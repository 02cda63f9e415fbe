"""Benchmark of ``xain-verify fix``: repair time against one ``check`` of the same tree.

Trees:

* the shipped M-VIPER tree ``trees/crowdnav/mviper.json`` (999 nodes), repaired
  for all four shipped specs; targets: at most 1 s, re-verification included,
  and at most 2x its nodes;
* a seeded CART tree of about 20,000 nodes fitted on the synthetic crowdnav
  states of ``benchmarks/verify.py`` (a rule-based driver with label noise),
  with thousands of violating leaves; targets: at most 5x one ``check``, at
  most 1.5x its nodes;
* the same driver with 60% of its still states relabelled ``stop`` (38%
  of the leaves violating); targets: at most 5x one ``check``, at most 1.5x.

Each figure is the best of ``--repeats`` runs in this process; ``check`` is
timed in the same run (``xain_verify.verify.check`` on the input tree, all
shipped specs), with the same repeats. The repair's time includes every
round's re-verification. The growth target is printed twice: for the default,
behaviour-minimal repair (no state outside the violating region changes
action) and for ``max_growth`` set to the target (the fewest leaves coarsened
or relabelled whole; how many is printed; timed once). Every target prints
MET or MISSED; the exit code is 0 only when all are met.

Run: ``python benchmarks/repair.py`` (``--quick``: the shipped tree only).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from verify import make_tree

from xain_verify import TreePolicy
from xain_verify.repair import fix
from xain_verify.verify import check

REPO = Path(__file__).resolve().parents[1]


def _best(fn, repeats: int):
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench(name, tree, *, repeats, limit_s=None, limit_ratio=None, limit_growth=None) -> bool:
    t_check, report = _best(lambda: check(tree), repeats)
    flagged = {v.leaf for r in report.trees[0].results for v in r.violations}
    t_fix, result = _best(lambda: fix(tree), repeats)
    s = result.summary
    ratio = t_fix / t_check
    growth = s["nodes_after"] / s["nodes_before"]
    ok = result.exit_code == 0
    verdict = []
    for target, value, shown in (
        (limit_s, t_fix, f"fix <= {limit_s} s"),
        (limit_ratio, ratio, f"fix <= {limit_ratio}x check"),
        (limit_growth, growth, f"nodes <= {limit_growth}x (behaviour-minimal)"),
    ):
        if target is not None:
            met = value <= target
            ok &= met
            verdict.append(f"{shown}: {'MET' if met else 'MISSED'}")
    print(
        f"{name}: {tree.node_count} nodes, {len(flagged)} violating leaves "
        f"({len(flagged) / tree.n_leaves:.0%}); check {t_check:.3f} s, fix {t_fix:.3f} s "
        f"({result.rounds} rounds, exit {int(result.exit_code)}), ratio {ratio:.2f}x, "
        f"growth {growth:.2f}x"
    )
    print(f"  {result.summary_line}")
    if limit_growth is not None:
        t0 = time.perf_counter()
        capped = fix(tree, max_growth=limit_growth)
        t_capped = time.perf_counter() - t0
        met = capped.exit_code == 0 and capped.tree.node_count <= limit_growth * tree.node_count
        ok &= met
        coarse = sum(any("max_growth" in n for n in c["decided_over_box"]) for c in capped.changes)
        shown = (
            f"{capped.tree.node_count / tree.node_count:.2f}x, {coarse} of "
            f"{len(capped.changes)} leaves coarsened or relabelled whole, {t_capped:.2f} s"
            if capped.exit_code == 0
            else capped.conflict.reason
        )
        print(f"  max_growth={limit_growth}: exit {int(capped.exit_code)}, {shown}")
        verdict.append(f"nodes <= {limit_growth}x (max_growth): {'MET' if met else 'MISSED'}")
    print(f"  targets: {'; '.join(verdict)}")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the shipped tree only")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    ok = bench(
        "trees/crowdnav/mviper.json",
        TreePolicy.load(REPO / "trees/crowdnav/mviper.json"),
        repeats=args.repeats,
        limit_s=1.0,
        limit_growth=2.0,
    )
    if not args.quick:
        ok &= bench(
            "synthetic CART (10,000 leaves)",
            make_tree(10_000),
            repeats=args.repeats,
            limit_ratio=5,
            limit_growth=1.5,
        )
        ok &= bench(
            "synthetic CART (10,000 leaves, freeze-prone: 60% of still states stop)",
            make_tree(10_000, stop_share=0.6),
            repeats=args.repeats,
            limit_ratio=5,
            limit_growth=1.5,
        )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
