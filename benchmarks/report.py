"""Benchmark of the HTML report and the tree views.

Report (the hard case: a tree with thousands of violations). A scikit-learn CART
is fitted (seeded) on random ``crowdnav`` states with random action labels, grown to
``--leaves`` leaves, so that a large share of its leaves violate the shipped specs
(a forward action with an obstacle ahead, a turn on a still scene...). ``check``
runs on it and the page is built from the first ``--violations`` violations
(default 1,000; a report trimmed to that many, as ``check --format json`` writes
it). Printed:

* the page's size in MB and bytes per violation: target at most 5 MB for 1,000;
* the time to build it (``render_report``);
* the time to open it in headless Chromium: navigation start to the load event
  plus two animation frames (the first paint), median of 3 fresh pages; target at
  most 2 s. Next to it, in the same run, a plain HTML page of the same size
  (paragraphs of text): the baseline a browser cannot beat by much, since a
  shared machine's load moves both.

Tree views: ``export --to dot|svg`` of the 5,873-node ``trees/crowdnav/xain.json``
with ``--leaf`` (its deepest leaf), ``--max-depth 4`` and ``--around N --radius 3``,
timed as a user runs them (subprocess, start-up included; the start-up alone,
``xain-verify --version``, is printed next to them): target at most 2 s each; the
same in process (load, view, DOT and SVG); and, when Graphviz is installed,
``dot -Tsvg`` of the ``--leaf`` view.

Run: ``python benchmarks/report.py`` (``--skip-browser`` without Chromium).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
XAIN = REPO / "trees" / "crowdnav" / "xain.json"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip


def big_report(leaves: int, keep: int):
    """A check report of a noisy CART with at most ``keep`` violations (first per spec)."""
    from sklearn.tree import DecisionTreeClassifier

    from xain_verify import load_schema
    from xain_verify.model import from_sklearn
    from xain_verify.verify import Report, TreeReport, check

    schema = load_schema("crowdnav")
    rng = np.random.default_rng(0)
    X = schema.sample(40_000, random_state=rng)
    y = rng.integers(0, 6, len(X))
    clf = DecisionTreeClassifier(max_leaf_nodes=leaves, random_state=0).fit(X, y)
    tree = from_sklearn(clf, schema=schema, provenance={"benchmark": "noisy CART"})
    report = check([tree], timeout=30.0)
    t = report.trees[0]
    total = sum(len(r.violations) for r in t.results)
    results, left = [], keep
    for r in t.results:
        kept = r.violations[: max(left, 0)]
        left -= len(kept)
        results.append(type(r)(**{**r.__dict__, "violations": kept}))
    trimmed = TreeReport(**{**t.__dict__, "results": results})
    return tree, Report(trees=[trimmed], time_s=report.time_s), total


def open_times(paths, repeats: int = 3) -> dict:
    """Median seconds from navigation start to load plus two frames, per page."""
    from playwright.sync_api import sync_playwright

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    out = {}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, headless=True, args=ARGS)
        for p in paths:
            times = []
            for _ in range(repeats):
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                t0 = time.perf_counter()
                page.goto(Path(p).as_uri())
                page.evaluate(
                    "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
                )
                times.append(time.perf_counter() - t0)
                page.close()
            out[p] = statistics.median(times)
        browser.close()
    return out


def plain_page(path: Path, size: int) -> None:
    n = size // 48 + 1
    body = "".join(f"<p>line {i} of plain text, lorem ipsum dolor</p>" for i in range(n))
    path.write_text(f"<!DOCTYPE html><html><body>{body}</body></html>")


def bench_report(args, tmp: Path) -> None:
    from xain_verify.report import render_report

    t0 = time.perf_counter()
    tree, report, total = big_report(args.leaves, args.violations)
    shown = sum(len(r.violations) for r in report.trees[0].results)
    print(
        f"tree: {tree.node_count:,} nodes, {tree.n_leaves:,} leaves; check: {total:,} "
        f"violations in {time.perf_counter() - t0:.1f} s (fit included); page of {shown:,}"
    )
    t0 = time.perf_counter()
    html = render_report(report)
    build = time.perf_counter() - t0
    page = tmp / "report.html"
    page.write_text(html)
    size = page.stat().st_size
    print(
        f"report: {size / 1e6:.2f} MB ({size / shown:,.0f} bytes per violation; target "
        f"<= 5 MB for 1,000): {'OK' if size <= 5e6 * shown / 1000 else 'OVER'}; built in "
        f"{build:.2f} s"
    )
    if args.skip_browser:
        return
    plain = tmp / "plain.html"
    plain_page(plain, size)
    times = open_times([page, plain])
    t, b = times[page], times[plain]
    print(
        f"open in headless Chromium: report {t:.2f} s, plain page of the same size {b:.2f} s "
        f"(ratio {t / b:.2f}); target <= 2 s: {'OK' if t <= 2 else 'OVER'} "
        f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )


def bench_views(tmp: Path) -> None:
    from xain_verify import TreePolicy

    tree = TreePolicy.load(XAIN)
    deepest = int(tree.leaves[np.argmax(tree.depths[tree.leaves])])
    views = {
        f"--leaf {deepest}": ["--leaf", str(deepest)],
        "--max-depth 4": ["--max-depth", "4"],
        f"--around {deepest} --radius 3": ["--around", str(deepest), "--radius", "3"],
    }
    base = [sys.executable, "-P", "-m", "xain_verify", "export", str(XAIN)]
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-P", "-m", "xain_verify", "--version"], check=True,
                   capture_output=True)  # fmt: skip
    startup = time.perf_counter() - t0
    print(f"views of {XAIN.name} ({tree.node_count:,} nodes); start-up alone {startup:.2f} s")
    for name, opts in views.items():
        for to in ("dot", "svg"):
            out = tmp / f"view.{to}"
            t0 = time.perf_counter()
            subprocess.run([*base, "--to", to, *opts, "-o", str(out)], check=True,
                           capture_output=True)  # fmt: skip
            dt = time.perf_counter() - t0
            print(f"  export --to {to} {name}: {dt:.2f} s, {out.stat().st_size / 1e3:.0f} kB: "
                  f"{'OK' if dt <= 2 else 'OVER'} (target <= 2 s)")  # fmt: skip
    from xain_verify.model import export_dot, export_svg, tree_view

    for name, kw in (
        (f"--leaf {deepest}", {"leaf": deepest}),
        ("--max-depth 4", {"max_depth": 4}),
        (f"--around {deepest} --radius 3", {"around": deepest, "radius": 3}),
    ):
        t0 = time.perf_counter()
        t = TreePolicy.load(XAIN)
        view = tree_view(t, **kw)
        export_dot(t, view=view), export_svg(t, view=view)
        print(f"  in process (load, view, dot and svg): {name}: {time.perf_counter() - t0:.3f} s")
    if shutil.which("dot"):
        out = tmp / "leaf.dot"
        subprocess.run([*base, "--to", "dot", "--leaf", str(deepest), "-o", str(out)], check=True,
                       capture_output=True)  # fmt: skip
        t0 = time.perf_counter()
        subprocess.run(["dot", "-Tsvg", str(out), "-o", str(tmp / "leaf.svg")], check=True)
        print(f"  graphviz dot -Tsvg of the --leaf view: {time.perf_counter() - t0:.2f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--leaves", type=int, default=3000)
    ap.add_argument("--violations", type=int, default=1000)
    ap.add_argument("--skip-browser", action="store_true")
    ap.add_argument("--views-only", action="store_true", help="the tree views only")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        bench_views(Path(d))
        if not args.views_only:
            bench_report(args, Path(d))


if __name__ == "__main__":
    main()
