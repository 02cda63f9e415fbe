"""xain-verify against a peer verifier (Veritas) and the naive z3 loop, in one run.

Veritas (``dtai-veritas``, a verifier for tree ensembles) answers box
questions: the largest output of a tree over a box of inputs. A spec is a box
question when its condition (with ``assume``) is a union of boxes: every
disjunct of its DNF bounds single features only. That is what this benchmark
finds out per spec, with the engine's own lowering (``Program.conjuncts``):

* ``goal-ahead-idle``: one box (goal distance and bearing bounds, 20 free
  cells);
* ``collision``: the union of 4 boxes (one occupied cell each);
* ``freezing`` and ``blocking`` are not boxes: ``moving_cells`` compares each
  cell across frames (a relation between features), which no box over the
  features expresses; neither does a count of cells (``count(...) >= 2``) or
  a sum of features. Veritas cannot express them; they are skipped.

The Veritas tree is built from the node arrays: one regression tree whose
leaf value is 1 when the leaf's action is forbidden, 0 otherwise; the test
``x <= t`` of a float32 input is ``x < nextafter(floor32(t))`` (``LtSplit``).
The query box is the condition's box intersected with the schema's domain,
half-open above (``[lo, nextafter(hi))``: every bound is a float32 value, so a
non-empty half-open interval holds a float32 value and the answers are exact
for float32 states). Per box, ``Config(MAX_OUTPUT).get_search(at, box)``
prunes the tree to the box, then:

* **verdict**: search until the first solution (A*: the optimum) or until
  nothing is left open: output 1 is a violation, none is a certificate;
* **all violating leaves**: with ``ignore_state_when_worse_than = 0.5``,
  search until nothing is left open; each solution is one violating leaf;
* **one witness**: the first solution's box, its lower corner (the smallest
  integer above it on integral features), replayed through the tree.

xain-verify: ``check(tree, [spec], first=True)`` (verdict and one witness)
and ``check(tree, [spec])`` (every violating leaf), in process, best of 5.
The naive z3 loop is ``benchmarks/verify.py``'s (one push/pop query per leaf
over its path). Every run asserts that the three agree leaf for leaf.

Trees: the shipped crowdnav and warehouse trees, the 20,143-node scale tree
of ``benchmarks/verify.py`` and random scikit-learn trees (the same generator,
780 and 5000 leaves, seeded).

``--cross-cost`` measures instead what ``check --cross-check cvc5`` costs next
to a plain check (library calls, every shipped spec) on the shipped 999-node
tree and the scale tree, and the command's wall time on the 999-node tree.

Run: ``python benchmarks/peers.py`` (``--quick``: the shipped 999-node tree
and one random tree; ``--no-naive`` skips the z3 loop; ``--cpu-time``: the
process's CPU time instead of wall time, steadier on a loaded machine; the
command's wall time of ``--cross-cost`` stays wall time).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from xain_verify import TreePolicy, _float32
from xain_verify.verify import check, domain_bounds, load_spec
from xain_verify.verify._intervals import Program

sys.path.insert(0, str(Path(__file__).resolve().parent))
bench = __import__("verify")  # benchmarks/verify.py: its trees and its naive z3 loop

REPO = Path(__file__).resolve().parents[1]
#: The clock every figure is read on: wall time, or with ``--cpu-time`` the
#: process's CPU time (cvc5 and Veritas run in this process, on its threads),
#: steadier on a shared, loaded machine.
CLOCK = time.perf_counter
SHIPPED = [
    "trees/crowdnav/mviper.json",
    "trees/crowdnav/freezing.json",
    "trees/crowdnav/xain.json",
    "trees/crowdnav/oscillation.json",
    "trees/warehouse/mviper.json",
    "trees/warehouse/xain_all.json",
]
SPECS = ["goal-ahead-idle", "collision", "freezing", "blocking"]


def condition_boxes(bound):
    """The condition as a union of closed boxes ``(lo, hi)`` over all features, each
    intersected with the domain; None when it is not a union of boxes.

    Bounds on single features are boxes. Of the engine's integer-linear atoms,
    those over 0/1 features with positive unit coefficients are boxes or unions
    of boxes: ``sum <= 0`` (``none``) fixes every cell to 0; ``sum >= 1``
    (``any``) is the union over its cells of that cell being 1. Anything else
    (a count other than 0 or at least 1, ``moving``, sums of features) is not.
    """
    program = Program(bound.condition, bound.schema)
    if not program.decidable:
        return None
    dlo, dhi = domain_bounds(bound.schema)
    boxes = []
    for c in program.conjuncts:
        if c.opaque or c.moving or c.mixed:
            return None
        lo, hi = dlo.copy(), dhi.copy()
        lo[c.support] = np.maximum(lo[c.support], c.blo)
        hi[c.support] = np.minimum(hi[c.support], c.bhi)
        parts = [(lo, hi)]
        for cols, coef, a, b in c.linear:
            feats = c.support[cols]
            if not (np.all(coef == 1) and (dlo[feats] == 0).all() and (dhi[feats] == 1).all()):
                return None
            if b <= 0 and a <= 0:
                for _, phi in parts:
                    phi[feats] = 0.0
            elif a == 1 and b >= len(feats):
                split = []
                for plo, phi in parts:
                    for f in feats.tolist():
                        qlo = plo.copy()
                        qlo[f] = 1.0
                        split.append((qlo, phi.copy()))
                parts = split
            else:
                return None
        boxes += [(plo, phi) for plo, phi in parts if (plo <= phi).all()]
    return boxes


def veritas_tree(tree, forbidden):
    """The tree as a Veritas AddTree: leaf value 1 where the action is forbidden."""
    import veritas

    at = veritas.AddTree(1, veritas.AddTreeType.REGR)
    vt = at.add_tree()
    split = _float32.next_up(_float32.floor_array(tree.threshold)).astype(np.float64)
    stack = [(0, vt.root())]
    while stack:
        n, v = stack.pop()
        if tree.is_leaf[n]:
            vt.set_leaf_value(v, 0, 1.0 if int(tree.action[n]) in forbidden else 0.0)
            continue
        vt.split(v, int(tree.feature[n]), float(split[n]))
        stack.append((int(tree.left[n]), vt.left(v)))
        stack.append((int(tree.right[n]), vt.right(v)))
    return at


def _box(lo, hi):
    import veritas

    up = _float32.next_up(hi.astype(np.float32)).astype(np.float64)
    return [veritas.Interval(float(a), float(b)) for a, b in zip(lo, up, strict=True)]


def veritas_run(at, boxes, *, every: bool):
    """Search each box: ``(violating leaf boxes, time)``; stops at the first violation
    unless ``every``."""
    import veritas

    t0 = CLOCK()
    found = []
    for lo, hi in boxes:
        cfg = veritas.Config(veritas.HeuristicType.MAX_OUTPUT)
        cfg.ignore_state_when_worse_than = 0.5
        if not every:
            cfg.stop_when_num_solutions_exceeds = 1
        search = cfg.get_search(at, _box(lo, hi))
        while search.step_for(10.0, 10_000) not in (
            veritas.StopReason.NO_MORE_OPEN,
            veritas.StopReason.NUM_SOLUTIONS_EXCEEDED,
        ):
            pass
        for i in range(search.num_solutions()):
            sol = search.get_solution(i)
            if sol.output >= 0.5:
                found.append((sol.box(), lo, hi))
        if found and not every:
            break
    return found, CLOCK() - t0


def veritas_state(box: dict, lo, hi, schema) -> np.ndarray:
    """A float32 state inside a Veritas solution box (and the query box)."""
    x = lo.copy()
    for f, iv in box.items():
        v = max(float(iv.lo), lo[f]) if not iv.lo_is_unbound() else lo[f]
        if schema.features[f].kind != "real":
            v = float(np.ceil(v))
        x[f] = float(np.float32(v))
    return np.minimum(x, hi)


def best(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = CLOCK()
        out = fn()
        times.append(CLOCK() - t0)
    return out, min(times)


def naive(tree, spec, *, first: bool):
    """The naive z3 loop: one query per leaf; its violating leaves and its time."""
    t0 = CLOCK()
    n = bench.Naive(tree, spec)
    out = []
    for leaf in tree.leaves.tolist():
        if n.leaf_sat(leaf):
            out.append(leaf)
            if first:
                break
    return out, CLOCK() - t0


def compare(name, tree, spec_name, *, repeats: int, with_naive: bool, rows: list) -> None:
    spec = load_spec(spec_name)
    if tree.schema.name not in spec.schemas:
        return
    bound = spec.bind(tree.schema)
    boxes = condition_boxes(bound)
    if boxes is None:
        rows.append((name, tree.node_count, spec_name, None))
        return
    first_r, t_first = best(lambda: check(tree, [spec], first=True), repeats)
    all_r, t_all = best(lambda: check(tree, [spec]), repeats)
    ours = all_r.trees[0].results[0].violating_leaves
    at = veritas_tree(tree, bound.forbidden)
    v_all = min((veritas_run(at, boxes, every=True) for _ in range(repeats)), key=lambda r: r[1])
    v_first = min((veritas_run(at, boxes, every=False) for _ in range(repeats)), key=lambda r: r[1])
    theirs = sorted(
        {int(tree.apply(veritas_state(b, lo, hi, tree.schema)[None])[0]) for b, lo, hi in v_all[0]}
    )
    assert theirs == ours, (name, spec_name, len(theirs), len(ours))
    if v_first[0]:  # Veritas' witness replays to a violating leaf
        b, lo, hi = v_first[0][0]
        x = veritas_state(b, lo, hi, tree.schema)
        assert int(tree.apply(x[None])[0]) in set(ours)
    else:
        assert not ours
    assert bool(first_r.trees[0].results[0].violations) == bool(ours)
    row = {
        "ours": (t_first, t_all),
        "veritas": (v_first[1], v_all[1]),
        "violating": len(ours),
        "boxes": len(boxes),
    }
    if with_naive:
        n_first, tn_first = naive(tree, spec, first=True)
        n_all, tn_all = naive(tree, spec, first=False)
        assert n_all == ours, (name, spec_name, "naive")
        assert (n_first[:1] == ours[:1]) if ours else not n_first
        row["naive"] = (tn_first, tn_all)
    rows.append((name, tree.node_count, spec_name, row))


def _ms(s: float) -> str:
    return f"{s * 1000:.2f}" if s < 1 else f"{s * 1000:,.0f}"


def table(rows) -> str:
    out = [
        "| tree | nodes | spec | boxes | violating | verdict / one witness: xain-verify, Veritas, "
        "naive z3 (ms) | every violating leaf: xain-verify, Veritas, naive z3 (ms) | "
        "Veritas / xain-verify (verdict, all) |",
        "|---|---:|---|---:|---:|---|---|---|",
    ]
    for name, nodes, spec, r in rows:
        if r is None:
            out.append(
                f"| {name} | {nodes:,} | {spec} | - | - | not a box condition: Veritas "
                "cannot express it | | |"
            )
            continue
        nv = r.get("naive")
        v = [_ms(r["ours"][0]), _ms(r["veritas"][0]), _ms(nv[0]) if nv else "-"]
        a = [_ms(r["ours"][1]), _ms(r["veritas"][1]), _ms(nv[1]) if nv else "-"]
        ratio = (r["veritas"][0] / r["ours"][0], r["veritas"][1] / r["ours"][1])
        out.append(
            f"| {name} | {nodes:,} | {spec} | {r['boxes']} | {r['violating']:,} | "
            f"{' / '.join(v)} | {' / '.join(a)} | {ratio[0]:.2f}x, {ratio[1]:.2f}x |"
        )
    return "\n".join(out)


def cross_check_cost(trees, repeats: int) -> None:
    """Cost of ``--cross-check cvc5`` next to a plain check, every shipped spec."""
    import subprocess
    import tempfile

    from xain_verify.verify import default_specs
    from xain_verify.verify._crosscheck import cross_check

    print("\nCross-check cost (every spec of the schema; library calls, best of runs)")
    print("| tree | nodes | check (s) | cross-check (s) | ratio | leaf verdicts | agreed |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for name, tree in trees:
        specs = default_specs(tree.schema.name)
        report, t_check = best(lambda: check(tree, specs), repeats)  # noqa: B023
        crossed, t_cross = best(lambda: cross_check(report), max(1, repeats // 2))  # noqa: B023
        print(
            f"| {name} | {tree.node_count:,} | {t_check:.3f} | {t_cross:.3f} | "
            f"{t_cross / t_check:.0f}x | {crossed.leaves:,} | {crossed.agreed} |"
        )
    # As a user runs it: the command's wall time (start-up included).
    name, tree = trees[0]
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "tree.json"
        tree.save(path)
        cmd = [sys.executable, "-m", "xain_verify", "check", str(path)]
        walls = []
        for extra in ([], ["--cross-check", "cvc5"]):
            t = []
            for _ in range(max(1, repeats // 2)):
                t0 = time.perf_counter()
                subprocess.run(cmd + extra, capture_output=True, check=False)
                t.append(time.perf_counter() - t0)
            walls.append(min(t))
    print(
        f"\n`xain-verify check {name}` wall time: {walls[0]:.2f} s; with `--cross-check cvc5`: "
        f"{walls[1]:.2f} s ({walls[1] / walls[0]:.1f}x)"
    )


def main(argv=None) -> int:
    import veritas  # noqa: F401  (fail early: `pip install dtai-veritas`)

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--no-naive", action="store_true")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--cross-cost", action="store_true", help="only the cross-check cost")
    p.add_argument("--cpu-time", action="store_true", help="CPU time, not wall time")
    args = p.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.cpu_time else time.perf_counter
    if args.cross_cost:
        scale = bench.make_tree(bench.SCALE_LEAVES, stop_share=bench.SCALE_STOP_SHARE)
        mviper = TreePolicy.load(REPO / SHIPPED[0])
        cross_check_cost([(SHIPPED[0], mviper), ("scale tree", scale)], args.repeats)
        return 0
    trees = [(path, TreePolicy.load(REPO / path)) for path in SHIPPED[: 1 if args.quick else None]]
    sizes = [780] if args.quick else [780, 5000]
    trees += [(f"random sklearn ({n} leaves)", bench.make_tree(n)) for n in sizes]
    if not args.quick:
        scale = bench.make_tree(bench.SCALE_LEAVES, stop_share=bench.SCALE_STOP_SHARE)
        trees.append(("scale tree (benchmarks/verify.py)", scale))
    rows: list = []
    for name, tree in trees:
        for spec in SPECS:
            naive_ok = not args.no_naive and tree.n_leaves <= 4000
            compare(name, tree, spec, repeats=args.repeats, with_naive=naive_ok, rows=rows)
    print(table(rows))
    ratios = [r["veritas"][k] / r["ours"][k] for *_, r in rows if r for k in (0, 1)]
    if ratios:
        print(
            f"\nVeritas / xain-verify over {len(ratios)} measurements: median "
            f"{statistics.median(ratios):.2f}x, min {min(ratios):.2f}x, max {max(ratios):.2f}x"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
