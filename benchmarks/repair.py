"""Benchmark of ``xain-verify fix``: repair time against one ``check`` of the same tree.

Trees:

* the shipped M-VIPER tree ``trees/crowdnav/mviper.json`` (999 nodes), repaired
  for all four shipped specs; target: at most 1 s, re-verification included;
* a seeded CART tree of about 20,000 nodes fitted on the synthetic crowdnav
  states of ``benchmarks/verify.py`` (a rule-based driver with label noise),
  with thousands of violating leaves; target: at most 5x one ``check``.

Each figure is the best of ``--repeats`` runs in this process; ``check`` is
timed in the same run (``xain_verify.verify.check`` on the input tree, all
shipped specs). The repair's time includes every round's re-verification.
Node growth (nodes before and after, leaves rewritten) is printed too, and
the same repair with ``split_moving=True`` (stillness split exactly on the
known obstacles' frames: the default before it became an option) as the
baseline, with its ratio to the default.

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


def bench(name: str, tree: TreePolicy, *, repeats: int, limit_s=None, limit_ratio=None) -> bool:
    t_check, report = _best(lambda: check(tree), repeats)
    flagged = {v.leaf for r in report.trees[0].results for v in r.violations}
    t_fix, result = _best(lambda: fix(tree), repeats)
    t_split, split = _best(lambda: fix(tree, split_moving=True), repeats)
    s = result.summary
    ratio = t_fix / t_check
    ok = result.exit_code == 0
    verdict = []
    if limit_s is not None:
        ok &= t_fix <= limit_s
        verdict.append(f"target <= {limit_s:g} s: {'met' if t_fix <= limit_s else 'MISSED'}")
    if limit_ratio is not None:
        ok &= ratio <= limit_ratio
        verdict.append(
            f"target <= {limit_ratio:g}x check: {'met' if ratio <= limit_ratio else 'MISSED'}"
        )
    print(
        f"{name}: {tree.node_count} nodes, {len(flagged)} violating leaves; "
        f"check {t_check:.3f} s, fix {t_fix:.3f} s ({result.rounds} rounds, exit "
        f"{int(result.exit_code)}), ratio {ratio:.2f}x; {', '.join(verdict)}"
    )
    print(f"  {result.summary_line}; growth {s['nodes_after'] / s['nodes_before']:.2f}x")
    print(
        f"  baseline split_moving=True: fix {t_split:.3f} s ({t_split / t_check:.2f}x check; "
        f"the default takes {t_fix / t_split:.2f}x its time), exit {int(split.exit_code)}, "
        f"{split.summary['nodes_after']} nodes after repair "
        f"(growth {split.summary['nodes_after'] / split.summary['nodes_before']:.2f}x)"
    )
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
    )
    if not args.quick:
        tree = make_tree(10_000)
        ok &= bench("synthetic CART (10,000 leaves)", tree, repeats=args.repeats, limit_ratio=5)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
