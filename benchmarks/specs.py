"""Benchmark: generating footprint specs, and checking with them on the 20k-node tree.

Targets (issue 21): ``spec footprint`` (``footprint_specs``) in at most 2 s;
``check`` with the generated footprint specs (as shipped in ``specs/strict/``:
``--tag forward``, three specs) on the 20,143-node benchmark tree of
``benchmarks/verify.py`` at most 2x the time of the shipped `collision` spec,
in the same run. Reported: the end-to-end ``check`` call (what a user waits
for: the tree's leaf boxes and content hash, shared by its specs, plus each
spec's engine time) and the specs' engine times alone (the report's
``time_s``, which include replaying every witness), best of 3; generation as
wall and process CPU time (the machine may be shared).

Run: ``python benchmarks/specs.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from verify import SCALE_LEAVES, SCALE_STOP_SHARE, make_tree

from xain_verify import load_schema
from xain_verify.specgen import footprint_specs
from xain_verify.verify import check, load_spec


def _generate(schema):
    t0, c0 = time.perf_counter(), time.process_time()
    files, _ = footprint_specs(schema, tags=("forward",))
    return time.perf_counter() - t0, time.process_time() - c0, files


def main() -> int:
    schema = load_schema("crowdnav")
    runs = [_generate(schema) for _ in range(3)]
    wall, cpu = min(r[0] for r in runs), min(r[1] for r in runs)
    files = runs[0][2]
    print(
        f"spec footprint -s crowdnav --tag forward: {wall:.3f} s wall, {cpu:.3f} s CPU "
        f"for {len(files)} specs (target <= 2 s)"
    )
    failures = int(cpu > 2.0)
    tree = make_tree(SCALE_LEAVES, stop_share=SCALE_STOP_SHARE)
    with tempfile.TemporaryDirectory() as d:
        specs = []
        for name, text in files.items():
            (Path(d) / name).write_text(text)
            specs.append(load_spec(Path(d) / name))

        def timed(chosen):
            t0 = time.perf_counter()
            report = check([tree], chosen)
            results = report.trees[0].results
            return time.perf_counter() - t0, sum(r.time_s for r in results), results

        base = [timed([load_spec("collision")]) for _ in range(3)]
        foot = [timed(specs) for _ in range(3)]
    b_wall, b_eng = min(r[0] for r in base), min(r[1] for r in base)
    f_wall, f_eng = min(r[0] for r in foot), min(r[1] for r in foot)
    n_b = len(base[0][2][0].violations)
    n_f = sum(len(r.violations) for r in foot[0][2])
    print(
        f"check, {tree.node_count}-node tree: collision {b_wall:.3f} s ({b_eng:.3f} s engine, "
        f"{n_b} violating leaves); {len(specs)} footprint specs {f_wall:.3f} s "
        f"({f_eng:.3f} s engine, {n_f} violating (spec, leaf) pairs)"
    )
    print(
        f"  ratio end to end {f_wall / b_wall:.2f}x (target <= 2x); "
        f"engine alone {f_eng / b_eng:.2f}x"
    )
    failures += int(f_wall / b_wall > 2.0)
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
