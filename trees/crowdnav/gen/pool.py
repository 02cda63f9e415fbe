"""Pool `xain-verify eval --json` files over worlds: success / crash / stuck / dither, 95% Wilson intervals.

``heldout_plus`` guided earlier tuning, so it is left out of the pool and
printed apart. Usage::

    python trees/crowdnav/gen/pool.py runs/h/heldout.json runs/h/heldout2.json
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict

from xain_verify.sim.metrics import wilson_interval

APART = {"heldout_plus"}


def _rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"


def main(paths: list[str]) -> None:
    pool: dict[str, list[dict]] = defaultdict(list)
    apart: dict[tuple[str, str], list[dict]] = defaultdict(list)
    order: list[str] = []
    for path in paths:
        with open(path) as f:
            doc = json.load(f)
        for r in doc["results"]:
            label = r["policy"]
            if label not in order:
                order.append(label)
            (apart[label, r["scenario"]] if r["scenario"] in APART else pool[label]).extend(
                r["episodes"]
            )
    print(
        "| policy | n | success | crash | stuck | dither | reversals/min |\n"
        "|---|---|---|---|---|---|---|"
    )
    rows = [(label, pool[label]) for label in order]
    rows += [(f"{label} ({world}, apart)", eps) for (label, world), eps in apart.items()]
    for label, eps in rows:
        n = len(eps)
        cells = [_rate(sum(e[k] for e in eps), n) for k in ("success", "crash", "stuck", "dither")]
        rev = sum(e["reversals_per_min"] for e in eps) / n
        print(f"| {label} | {n} | {' | '.join(cells)} | {rev:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
