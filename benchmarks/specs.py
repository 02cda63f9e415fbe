"""Benchmark: generating footprint specs, and checking with them on the 20k-node tree.

Targets (issue 21): ``footprint_specs`` (what ``spec footprint`` runs) in at most
2 s; ``check`` with the generated footprint specs on the 20,143-node benchmark
tree of ``benchmarks/verify.py`` at most 2x the time of the shipped `collision`
spec, in the same run. Engine times (the report's ``time_s``), best of 3.

Run: ``python benchmarks/specs.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from verify import SCALE_LEAVES, SCALE_STOP_SHARE, make_tree

from xain_verify import load_schema
from xain_verify.specgen import footprint_specs
from xain_verify.verify import check, load_spec


def _best(f, repeats=3):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> int:
    import tempfile

    schema = load_schema("crowdnav")
    gen, (files, _) = _best(lambda: footprint_specs(schema))
    print(f"footprint_specs(crowdnav): {gen:.3f} s for {len(files)} specs (target <= 2 s)")
    tree = make_tree(SCALE_LEAVES, stop_share=SCALE_STOP_SHARE)
    failures = int(gen > 2.0)
    with tempfile.TemporaryDirectory() as d:
        specs = []
        for name, text in files.items():
            (Path(d) / name).write_text(text)
            specs.append(load_spec(Path(d) / name))
        collision = [load_spec("collision")]

        def engine(chosen):
            report = check([tree], chosen)
            return sum(r.time_s for r in report.trees[0].results), report

        base_t = min(engine(collision)[0] for _ in range(3))
        runs = [engine(specs) for _ in range(3)]
        foot_t = min(t for t, _ in runs)
        n_viol = sum(len(r.violations) for r in runs[0][1].trees[0].results)
    ratio = foot_t / base_t
    print(
        f"check, {tree.node_count}-node tree: collision {base_t:.3f} s; "
        f"{len(specs)} footprint specs {foot_t:.3f} s ({n_viol} violating (spec, leaf) pairs); "
        f"ratio {ratio:.2f}x (target <= 2x)"
    )
    failures += int(ratio > 2.0)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
