"""Benchmark of ``xain-verify check``: the engine against a naive z3 baseline.

Trees: scikit-learn CART fitted (seeded) on synthetic labelled ``crowdnav``
states, grown to 780, 5000 and 50000 leaves (1559, 9999 and 99999 nodes). The
states mix still scenes (all three frames equal) with moving ones; the labels
come from a simple rule-based driver with 20% label noise, so the trees are
large and contain stop leaves reachable by still states.

For each tree and shipped spec the benchmark prints the engine's wall time
(``xain_verify.verify.check``; the per-tree box preparation is included in the
total), and the naive baseline's in the same run: one z3 solver, and per leaf
``push``, the leaf's path conditions (float32 thresholds), the "action is
forbidden" constant, ``check``, ``pop``; no interval reasoning. It asserts
that both give the same verdict and the same violating leaves.

The naive baseline on every leaf takes minutes beyond the first tree; on the
larger trees it runs on a seeded sample of leaves (the printed time is
extrapolated to all leaves and marked "sampled"), and the verdict check is on
that sample.

The scale section (``--scale`` runs it alone) times ``xain-verify check`` as a
user runs it, in subprocesses with compiled bytecode (as an installed package
has), on a 20,143-node tree with more than 4,000 violating leaves (fitted on
freeze-prone labels: 30% of the still states relabelled stop):

* ``check --format json -o FILE`` wall time minus the start-up time (``check``
  on a 79-node tree), against a naive per-leaf z3 loop over every leaf and
  shipped spec (push/pop, witness from the model, confirmed with scikit-learn's
  ``predict``): target at least 20x, verdicts identical leaf for leaf;
* start-up on the 79-node tree: target at most 0.5 s (printed next to a bare
  ``python -c pass`` and ``python -c "import numpy"`` on the same machine);
* report bytes per violating leaf: target at most a tenth of format 1's.

``--before DIR`` runs the same commands in a checkout of an earlier commit
(``git worktree add --detach /tmp/xv-before 69c40a4``) in the same run, and
prints before/after side by side.

The horizon section (``--horizon`` runs it alone) times ``check --horizon K``
(:func:`xain_verify.verify.check_horizon`, the shipped ``spin-back`` spec) for K
= 1..6 on the shipped 999-node ``trees/crowdnav/mviper.json`` (target: K = 4
within 10 s to the verdict), the 3,803-node ``xain.json`` and the seeded
1559-node synthetic tree: the time to the verdict (building the unrolled query
and its first answer), to the first witness trace (with the witness
preferences), and to five traces, with each K's ratio to K = 1 in the same run.

Run: ``python benchmarks/verify.py`` (``--quick`` for the 1559-node tree only).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import z3
from sklearn.tree import DecisionTreeClassifier

from xain_verify import load_schema
from xain_verify.model import from_sklearn
from xain_verify.verify import check, default_specs, domain_bounds
from xain_verify.verify._smt import Vars, encode

SEED = 20261212
SIZES = [(780, None), (5000, 1500), (50000, 500)]  # (leaves, naive sample size or None = all)


def synthetic_states(n: int, rng: np.random.Generator, schema) -> tuple[np.ndarray, np.ndarray]:
    """Labelled crowdnav states: a rule-based driver with 20% label noise."""
    g = schema.grid
    X = np.zeros((n, schema.n_features), dtype=np.float32)
    X[:, 0] = rng.uniform(0, 20, n)
    X[:, 1] = rng.uniform(-math.pi, math.pi, n)
    X[:, 2] = rng.integers(0, schema.n_actions, n)
    t = (rng.random((n, g.rows, g.cols)) < 0.15).astype(np.float32)
    still = rng.random(n) < 0.5
    frames = [t]
    for _ in range(len(g.frames) - 1):
        flip = (rng.random(t.shape) < 0.05) & ~still[:, None, None]
        frames.append(np.abs(frames[-1] - flip))
    for f, occ in enumerate(frames):
        X[:, g.indices(f).ravel()] = occ.reshape(n, -1)
    a = {name: schema.action_index(name) for name in schema.action_names}
    y = np.full(n, a["forward"])
    y[X[:, 1] > 0.3] = a["forward-left"]
    y[X[:, 1] < -0.3] = a["forward-right"]
    near = t[:, 2:4, 3:7].sum((1, 2)) > 0
    y[near & (X[:, 1] > 0)] = a["slow-forward-left"]
    y[near & (X[:, 1] <= 0)] = a["slow-forward-right"]
    blocked = t[:, 0:2, 4:6].sum((1, 2)) > 0
    left_free = t[:, :3, 6:].sum((1, 2)) < t[:, :3, :4].sum((1, 2))
    y[blocked] = np.where(left_free[blocked], a["rotate-left"], a["rotate-right"])
    y[blocked & (rng.random(n) < 0.15)] = a["stop"]
    y[X[:, 0] < 0.5] = a["stop"]
    noise = rng.random(n) < 0.2
    y[noise] = rng.integers(0, schema.n_actions, int(noise.sum()))
    return X, y


def make_tree(leaves: int, seed: int = SEED, *, stop_share: float = 0.0):
    """A CART tree on synthetic states; ``stop_share`` relabels that share of the
    still states as stop (a freeze-prone driver: many violating leaves)."""
    schema = load_schema("crowdnav")
    rng = np.random.default_rng(seed + leaves)
    X, y = synthetic_states(max(20000, 4 * leaves), rng, schema)
    if stop_share:
        g = schema.grid
        still = (X[:, g.indices(0).ravel()] == X[:, g.indices(1).ravel()]).all(1)
        y[still & (rng.random(y.size) < stop_share)] = schema.action_index("stop")
    clf = DecisionTreeClassifier(max_leaf_nodes=leaves, random_state=seed).fit(X, y)
    return from_sklearn(
        clf,
        schema=schema,
        provenance={
            "method": "benchmark",
            "seed": seed,
            "leaves": leaves,
            **({"stop_share": stop_share} if stop_share else {}),
        },
    )


class Naive:
    """One z3 query per leaf over its path conditions, with push/pop."""

    def __init__(self, tree, spec) -> None:
        schema = tree.schema
        self.tree = tree
        self.bound = spec.bind(schema)
        # The same encoding as the engine's (Vars: Bool / Int / Real), over every feature.
        self.xs = Vars(schema, range(schema.n_features))
        dlo, dhi = domain_bounds(schema)
        self.solver = z3.Solver()
        for i in self.xs:
            if self.xs.kind[i] != "bool":
                self.solver.add(self.xs.ge(i, dlo[i]), self.xs.le(i, dhi[i]))
        self.solver.add(encode(self.bound.condition, self.xs))
        self.t32 = tree._threshold32

    def leaf_sat(self, leaf: int, *, keep: bool = False) -> bool:
        """Whether the leaf's query is SAT; with ``keep`` a SAT query stays pushed (the
        caller reads the model, then pops)."""
        tree = self.tree
        s = self.solver
        s.push()
        for node, went_left in tree.path(leaf):
            f = int(tree.feature[node])
            t = np.float32(self.t32[node])
            if went_left:
                s.add(self.xs.le(f, float(t)))
            else:
                s.add(self.xs.ge(f, float(np.nextafter(t, np.float32(np.inf)))))
        s.add(z3.BoolVal(int(tree.action[leaf]) in self.bound.forbidden))
        r = s.check()
        if not (keep and r == z3.sat):
            s.pop()
        if r == z3.unknown:
            raise RuntimeError("naive baseline: unknown")
        return r == z3.sat


def run(sizes, *, repeats: int = 3) -> int:
    print(
        f"xain-verify check benchmark (seed {SEED}); times in seconds, z3 {z3.get_version_string()}"
    )
    failures = 0
    for leaves, sample in sizes:
        t0 = time.perf_counter()
        tree = make_tree(leaves)
        gen = time.perf_counter() - t0
        specs = default_specs("crowdnav")
        print(
            f"\ntree: {tree.node_count} nodes, {tree.n_leaves} leaves, depth {tree.max_depth} "
            f"(generated and fitted in {gen:.1f} s)"
        )
        print(f"  engine and naive baseline: best of {repeats} runs each")
        # Both sides get the best of `repeats` runs (a shared machine: the minimum is the
        # least disturbed); memory on a separate run.
        best = None
        for _ in range(repeats):
            report = check([tree], specs)
            if best is None or report.time_s < best.time_s:
                best = report
        tracemalloc.start()
        check([tree], specs)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        tr = best.trees[0]
        print(
            f"  engine: all {len(specs)} specs in {tr.time_s:.4f} s (box preparation "
            f"{tr.prepare_time_s:.4f} s), peak memory {peak / 2**20:.0f} MiB "
            f"({peak / tree.node_count:.0f} B/node)"
        )
        leaf_ids = tree.leaves
        if sample is not None and sample < leaf_ids.size:
            rng = np.random.default_rng(SEED)
            chosen = np.sort(rng.choice(leaf_ids, size=sample, replace=False))
        else:
            chosen = leaf_ids
        sampled = chosen.size < leaf_ids.size
        naive_total = 0.0
        print(
            f"  {'spec':16} {'verdict':10} {'viol.':>6} {'interv.':>7} {'z3':>4} {'engine':>9} "
            f"{'naive':>9} {'ratio':>8}"
        )
        for r in tr.results:
            spec = next(s for s in specs if s.name == r.name)
            naive = Naive(tree, spec)
            nt = math.inf
            for _ in range(repeats):
                t1 = time.perf_counter()
                naive_viol = [int(leaf) for leaf in chosen if naive.leaf_sat(int(leaf))]
                nt = min(nt, (time.perf_counter() - t1) * leaf_ids.size / chosen.size)
            naive_total += nt
            engine_viol = sorted(set(r.violating_leaves) & set(chosen.tolist()))
            same = engine_viol == naive_viol and (
                sampled or (r.verdict == "violated") == bool(naive_viol)
            )
            failures += not same
            print(
                f"  {r.name:16} {r.verdict:10} {len(r.violations):6d} {r.by_intervals:7d} "
                f"{r.z3_queries:4d} {r.time_s:9.4f} {nt:9.3f}{'*' if sampled else ' '} "
                f"{nt / r.time_s:7.0f}x {'' if same else '  MISMATCH'}"
            )
        print(
            f"  total: engine {tr.time_s:.4f} s, naive {naive_total:.2f} s"
            f"{' (extrapolated from ' + str(chosen.size) + ' sampled leaves, *)' if sampled else ''}, "
            f"ratio {naive_total / tr.time_s:.0f}x; verdicts "
            f"{'identical' if not failures else 'DIFFER'}"
            f"{' on the sampled leaves' if sampled else ''}"
        )
        if tree.node_count < 2000:
            failures += _relational_demo(tree, chosen)
            ok = tr.time_s <= 0.1 and naive_total / tr.time_s >= 50
            print(f"  target (<= 0.1 s and >= 50x): {'met' if ok else 'NOT MET'}")
        elif tree.node_count > 50000:
            # Issue 8: the whole engine (boxes, decisions, witness replay) on all shipped specs.
            print(f"  target (engine <= 0.5 s): {'met' if tr.time_s <= 0.5 else 'NOT MET'}")
    from xain_verify import TreePolicy

    hand = TreePolicy.load(Path(__file__).resolve().parents[1] / "trees/examples/handbuilt.json")
    small = make_tree(SIZES[0][0])
    failures += _float32_cases([("hand", hand), (str(small.node_count), small)])
    assert failures == 0, f"{failures} verdict mismatches between the engine and the baseline"
    return 0


RELATIONAL = """name = "relational-demo"
description = "Not shipped: a relational condition that intervals leave to z3."
schemas = ["crowdnav"]
condition = "goal_dist - 4 * goal_bearing <= 2 and moving_cells <= 1"
forbidden = "tagged(stop)"
"""


def _relational_demo(tree, chosen) -> int:
    """A relational spec (two real features in one comparison): the engine's z3 path."""
    import tempfile
    from pathlib import Path

    from xain_verify.verify import load_spec

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "relational-demo.toml"
        p.write_text(RELATIONAL)
        spec = load_spec(p)
        r = check([tree], [spec]).trees[0].results[0]
        naive = Naive(tree, spec)
        t1 = time.perf_counter()
        naive_viol = [int(leaf) for leaf in chosen if naive.leaf_sat(int(leaf))]
        nt = time.perf_counter() - t1
    same = sorted(set(r.violating_leaves) & set(chosen.tolist())) == naive_viol
    print(
        f"  extra (not shipped, not in the totals): {spec.name}: "
        f"`goal_dist - 4 * goal_bearing <= 2 and moving_cells <= 1`, {r.verdict}, "
        f"{len(r.violations)} violating, {r.by_intervals} by intervals, {r.z3_queries} z3 "
        f"queries; engine {r.time_s:.4f} s, naive {nt:.3f} s, ratio {nt / r.time_s:.0f}x"
        f"{'' if same else '  MISMATCH'}"
    )
    return int(not same)


#: Relational conditions over float32 features that the engine decides exactly (issue 14):
#: (condition, verdict on trees/examples/handbuilt.json with every action forbidden).
FLOAT32_CASES = [
    ("goal_dist + goal_bearing == 0.1", "certified"),  # a float32 sum is dyadic: UNSAT
    ("goal_dist * goal_bearing == 1", "violated"),  # 2 * 0.5, not z3's real 3.33 * 0.3
    ("moving_cells + goal_dist <= 1", "violated"),
]


def _float32_cases(trees) -> int:
    """The float32-exact cases at ``--timeout 1`` on each tree: verdict, undecided leaves, time.

    The target (decided correctly within 1 s) is checked on the hand-built tree in
    the default mode; other rows are figures (undecided leaves are exit 3, never
    certified).
    """
    import tempfile
    from pathlib import Path

    from xain_verify.verify import load_spec

    failures = 0
    print("\nrelational float32 cases (timeout 1 s per leaf, forbidden = every action):")
    print(f"  {'condition':34} {'tree':>6} {'mode':12} {'verdict':10} {'undec.':>6} {'time s':>8}")
    with tempfile.TemporaryDirectory() as d:
        for n, (condition, expected) in enumerate(FLOAT32_CASES):
            p = Path(d) / f"case{n}.toml"
            p.write_text(
                f'name = "case{n}"\ndescription = "d"\nschemas = ["crowdnav"]\n'
                f'condition = "{condition}"\nforbidden = "actions"\n'
            )
            spec = load_spec(p)
            for label, tree in trees:
                # --solver-only (the cross-check mode, z3 on every leaf) on the small tree only.
                for solver_only in (False, True) if label == "hand" else (False,):
                    t0 = time.perf_counter()
                    r = check([tree], [spec], timeout=1, solver_only=solver_only)
                    dt = time.perf_counter() - t0
                    res = r.trees[0].results[0]
                    # Target: decided correctly within 1 s (default mode, hand-built tree).
                    ok = label != "hand" or solver_only or (res.verdict == expected and dt <= 1.0)
                    failures += not ok
                    print(
                        f"  {condition:34} {label:>6} {'solver-only' if solver_only else 'default':12} "
                        f"{res.verdict:10} {len(res.undecided):6d} {dt:8.3f}{'' if ok else '  NOT MET'}"
                    )
    return failures


# ----------------------------------------------------------------------------- scale

SCALE_LEAVES = 10072  # 20,143 nodes
SCALE_STOP_SHARE = 0.3  # freeze-prone labels: 4,053 violating leaves (4,536 (spec, leaf) pairs)
STARTUP_LEAVES = 40  # 79 nodes
REPO = Path(__file__).resolve().parents[1]


def naive_full(tree, spec, clf) -> tuple[list[int], int]:
    """Every leaf through the naive loop; on SAT the model's state is confirmed with
    scikit-learn. Returns (SAT leaves, SAT leaves whose state did not replay)."""
    naive = Naive(tree, spec)
    xs, s = naive.xs, naive.solver
    forbidden = sorted(naive.bound.forbidden)
    sat, unconfirmed = [], 0
    for leaf in tree.leaves.tolist():
        if not naive.leaf_sat(leaf, keep=True):
            continue
        model = s.model()
        x = np.zeros(tree.schema.n_features, dtype=np.float32)
        for i, v in xs.values(model).items():
            x[i] = float(v)
        s.pop()
        sat.append(leaf)
        unconfirmed += int(clf.predict(x[None])[0]) not in forbidden
    return sat, unconfirmed


class Cli:
    """``python -m xain_verify`` run in a source folder, with compiled bytecode."""

    def __init__(self, folder: Path, cache: Path) -> None:
        self.folder = folder
        self.env = {**os.environ, "PYTHONPYCACHEPREFIX": str(cache)}
        subprocess.run(
            [sys.executable, "-m", "compileall", "-q", "xain_verify"],
            cwd=folder, env=self.env, check=True, capture_output=True,
        )  # fmt: skip

    def time(self, *args) -> float:
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, *map(str, args)], cwd=self.folder, env=self.env, capture_output=True
        )
        wall = time.perf_counter() - t0
        if proc.returncode not in (0, 1):
            raise RuntimeError(f"{args}: exit {proc.returncode}: {proc.stderr.decode()[-500:]}")
        return wall

    def best(self, *args, repeats: int = 5) -> float:
        return statistics.median(self.time(*args) for _ in range(repeats))


def run_scale(before: Path | None) -> int:
    from xain_verify.model import to_sklearn
    from xain_verify.verify import load_report

    print("\nscale: check as a user runs it (subprocesses, compiled bytecode; wall times, s)")
    tree = make_tree(SCALE_LEAVES, stop_share=SCALE_STOP_SHARE)
    small = make_tree(STARTUP_LEAVES)
    huge = make_tree(SIZES[-1][0])
    specs = default_specs("crowdnav")
    failures = 0
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        tree.save(d / "big.json")
        small.save(d / "small.json")
        huge.save(d / "huge.json")
        folders = {"after": REPO} if before is None else {"before": before, "after": REPO}
        rows = {}
        for label, folder in folders.items():
            cli = Cli(folder, d / f"pyc-{label}")
            start = cli.best("-m", "xain_verify", "check", d / "small.json")
            out = d / f"{label}.json"
            walls = [
                cli.time(
                    "-m", "xain_verify", "check", d / "big.json", "--format", "json", "-o", out
                )
                for _ in range(3)
            ]
            doc = json.loads(out.read_text())
            n_viol = sum(len(s["violations"]) for s in doc["trees"][0]["specs"])
            engine_huge = []  # the report's own time_s: engine, not start-up or writing
            huge_args = ["check", d / "huge.json", "--format", "json", "-o", d / "huge-out.json"]
            for _ in range(2):
                cli.time("-m", "xain_verify", *huge_args)
                engine_huge.append(json.loads((d / "huge-out.json").read_text())["time_s"])
            rows[label] = dict(
                huge=min(engine_huge),
                start=start,
                wall=min(walls),
                engine=doc["time_s"],
                bytes=out.stat().st_size,
                violations=n_viol,
                bare=cli.best("-c", "pass"),
                numpy=cli.best("-c", "import numpy"),
            )
        after = load_report(d / "after.json").trees[0]
    engine_viol = {r.name: r.violating_leaves for r in after.results}
    distinct = len(set().union(*map(set, engine_viol.values())))
    print(
        f"  tree: {tree.node_count} nodes, {tree.n_leaves} leaves; {distinct} violating leaves "
        f"({sum(map(len, engine_viol.values()))} (spec, leaf) pairs) over {len(specs)} specs"
    )
    if distinct <= 4000:
        print("  NOT the intended workload: 4,000 violating leaves or fewer")
        failures += 1
    clf = to_sklearn(tree)
    t0 = time.perf_counter()
    unconfirmed = mismatches = 0
    for spec in specs:
        sat, bad = naive_full(tree, spec, clf)
        unconfirmed += bad
        if sat != engine_viol[spec.name]:
            mismatches += 1
            print(f"  {spec.name}: MISMATCH between the engine and the naive loop")
    failures += mismatches
    naive = time.perf_counter() - t0
    print(
        f"  naive per-leaf z3 loop, all specs: {naive:.2f} s; verdicts "
        f"{'identical leaf for leaf' if not mismatches else 'DIFFER'}"
        f"{f' ({unconfirmed} naive witnesses did not replay in sklearn)' if unconfirmed else ''}"
    )
    print(f"  {'':34}" + "".join(f"{k:>12}" for k in rows))
    lines = [
        ("start-up, 79-node tree", "start", "{:.3f}"),
        ("  python -c pass", "bare", "{:.3f}"),
        ("  python -c 'import numpy'", "numpy", "{:.3f}"),
        ("check --format json, wall", "wall", "{:.3f}"),
        ("  engine (report time_s)", "engine", "{:.3f}"),
        ("  wall minus start-up", None, "{:.3f}"),
        ("naive / (wall minus start-up)", "ratio", "{:.1f}x"),
        (f"engine, {huge.node_count}-node tree", "huge", "{:.3f}"),
        ("report bytes", "bytes", "{:,}"),
        ("report bytes per violating leaf", "per", "{:,.0f}"),
    ]
    for r in rows.values():
        r["net"] = r["wall"] - r["start"]
        r["ratio"] = naive / r["net"]
        r["per"] = r["bytes"] / r["violations"]
    for name, key, fmt in lines:
        key = key or "net"
        print(f"  {name:34}" + "".join(f"{fmt.format(r[key]):>12}" for r in rows.values()))
    a = rows["after"]
    targets = [
        (f"check --format json >= 20x the naive loop: {a['ratio']:.1f}x", a["ratio"] >= 20),
        (f"start-up <= 0.5 s: {a['start']:.3f} s", a["start"] <= 0.5),
        (f"{huge.node_count}-node engine <= 0.5 s: {a['huge']:.3f} s", a["huge"] <= 0.5),
        (
            f"report bytes per violating leaf <= 400 (a tenth of format 1's ~4 kB): {a['per']:.0f}",
            a["per"] <= 400,
        ),
    ]
    if "before" in rows:
        b = rows["before"]
        targets.append(
            (f"bytes per leaf <= a tenth of before's: {a['per']:.0f} vs {b['per']:.0f}",
             a["per"] * 10 <= b["per"])
        )  # fmt: skip
    for text, ok in targets:
        print(f"  target: {text}: {'met' if ok else 'NOT MET'}")
    assert failures == 0, "the engine and the naive loop disagree, or the tree is not the workload"
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="only the 1559-node tree")
    p.add_argument("--scale", action="store_true", help="only the scale section")
    p.add_argument("--horizon", action="store_true", help="only the horizon section")
    p.add_argument(
        "--before",
        type=Path,
        metavar="DIR",
        help="also run the scale section's commands in this checkout (an earlier commit)",
    )
    args = p.parse_args(argv)
    if args.horizon:
        return run_horizon()
    if args.scale:
        return run_scale(args.before)
    code = run(SIZES[:1] if args.quick else SIZES)
    if not args.quick:
        code |= run_scale(args.before)
    return code


def run_horizon(ks=range(1, 7)) -> int:
    """``check --horizon K`` per K: to the verdict, to one witness, to five."""
    from xain_verify import TreePolicy
    from xain_verify.verify import _horizon as H
    from xain_verify.verify import check_horizon

    root = Path(__file__).resolve().parents[1]
    trees = [
        ("crowdnav/mviper.json", TreePolicy.load(root / "trees/crowdnav/mviper.json")),
        ("crowdnav/xain.json", TreePolicy.load(root / "trees/crowdnav/xain.json")),
        ("synthetic 1559", make_tree(780)),
    ]
    spec = H.load_horizon_spec("spin-back")
    print("\n## check --horizon K (spin-back), seconds; ratio to K = 1 in brackets")
    print("| tree | nodes | K | verdict | to verdict | to 1 witness | to 5 witnesses |")
    print("|---|---|---|---|---|---|---|")
    code = 0
    for name, tree in trees:
        base = None
        for k in ks:
            t0 = time.perf_counter()
            q = H._Query(tree, H._Bound(spec, tree.schema), k, 600)
            status, _ = q._ask([])
            verdict_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            r1 = check_horizon(tree, spec, steps=k, max_traces=1, timeout=600)
            one_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            r5 = check_horizon(tree, spec, steps=k, max_traces=5, timeout=600)
            five_s = time.perf_counter() - t0
            verdict = r5.verdict
            if (status == "unsat") != (verdict == "certified") or r1.verdict != verdict:
                print(f"MISMATCH on {name}, K = {k}: {status}, {r1.verdict}, {verdict}")
                code = 1
            base = base or (verdict_s, one_s, five_s)
            cells = [
                f"{x:.2f} ({x / b:.1f}x)"
                for x, b in zip((verdict_s, one_s, five_s), base, strict=True)
            ]
            print(f"| {name} | {tree.node_count} | {k} | {verdict} | " + " | ".join(cells) + " |")
            if name == "crowdnav/mviper.json" and k == 4 and verdict_s > 10:
                print(f"TARGET MISSED: K = 4 on mviper.json took {verdict_s:.1f} s to the verdict")
    return code


if __name__ == "__main__":
    sys.exit(main())
