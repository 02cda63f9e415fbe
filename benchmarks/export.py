"""Benchmark of the deployed tree: the C header against the Python-side ways to run it.

All in one run, on the same states:

* the C header (``export --to c``), compiled with the system compiler at
  ``-O2`` (the flags ``verify-export`` uses), timed inside C with
  ``clock_gettime(CLOCK_THREAD_CPUTIME_ID)`` (the thread's CPU time: on a
  shared machine, time spent descheduled is not the header's) over
  1,000,000 decisions, for both header styles
  (``nested`` if-else, the default, and the branch-free ``walk``), in three
  modes: *throughput* (independent decisions: the CPU may overlap them),
  *latency* (each state's address waits for the previous decision: no two
  overlap) and *control loop* (as latency, and each state is first copied
  into an observation buffer, as a sensor driver writes it; the copy is in
  the time);
* ``TreePolicy.predict`` (numpy), scikit-learn's ``predict`` (the
  ``export --to sklearn`` model) and onnxruntime (``export --to onnx``, one
  thread), each on the whole batch and on one state per call;
* export time of a 20,000-node tree (``export_c`` both styles,
  ``export_onnx``; the one-off ``import onnx`` is not included).

Every figure is the best of ``--repeats`` in the thread's CPU time (Python:
``time.thread_time``; onnxruntime runs with one thread, on the caller's).

State sets: random states of the schema's domain, and a state inside every
leaf, repeated and shuffled to 1,000,000 (every path equally often: the hard
case for the branch predictor). Each set is run as 1,000,000 distinct states
(852 MB for 213 features: every state comes from memory) and, marked
"(cached)", as its first 4,096 states cycled (in cache, as a fresh
observation is). Targets: at most 200 ns a decision for the default header on
``trees/crowdnav/xain.json`` in the control-loop mode over the 1,000,000
distinct states; a 20k-node export in at most 1 s. Exits 1 when a target is
missed.

Run: ``python benchmarks/export.py`` (``--quick``: 100,000 states, no table of
styles by tree size). Needs a C compiler and the ``deploy`` extra.
"""

from __future__ import annotations

import argparse
import ctypes
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from verify import make_tree

from xain_verify import TreePolicy
from xain_verify.deploy import equivalence_states, export_c, export_onnx
from xain_verify.deploy._c import DEFAULT_STYLE
from xain_verify.deploy._compile import WARNING_FLAGS, require_compiler

REPO = Path(__file__).resolve().parents[1]
SEED = 2024

_BENCH = """#define _POSIX_C_SOURCE 199309L
#include <string.h>
#include <time.h>
#include "policy.h"

double xain_bench(const float *obs, long n_states, long n, int mode, long *checksum);

/* n decisions cycling over n_states states; ns per decision. mode 0: independent
 * decisions; 1: each state's address waits for the previous decision; 2: as 1, and
 * each state is first copied into the observation buffer, as a sensor driver would. */
double xain_bench(const float *obs, long n_states, long n, int mode, long *checksum)
{
    struct timespec t0, t1;
    volatile int zero_v = 0;
    int zero = zero_v, dependent = mode > 0;
    long i, k = 0, acc = 0;
    float buffer[XAIN_POLICY_N_FEATURES];
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    for (i = 0; i < n; ++i) {
        const float *x = obs + k * XAIN_POLICY_N_FEATURES;
        int a;
        if (mode == 2) {
            memcpy(buffer, x, sizeof buffer);
            x = buffer;
        }
        a = xain_policy(x);
        acc += a;
        if (++k == n_states) {
            k = 0;
        }
        if (dependent) {
            k += a & zero; /* the next state's address waits for this decision */
        }
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    *checksum = acc;
    return ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / (double)n;
}
"""


def compile_bench(header: str):
    cc = require_compiler()
    with tempfile.TemporaryDirectory(prefix="xain-bench-") as tmp:
        d = Path(tmp)
        (d / "policy.h").write_text(header)
        (d / "bench.c").write_text(_BENCH)
        lib = d / "bench.so"
        cmd = [*cc, *WARNING_FLAGS, "-O2", "-shared", "-fPIC", "-o", str(lib), str(d / "bench.c")]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        handle = ctypes.CDLL(str(lib))
    fn = handle.xain_bench
    fn.restype = ctypes.c_double
    fn.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_int,
                   ctypes.POINTER(ctypes.c_long)]  # fmt: skip

    def run(X: np.ndarray, n: int, mode: int, repeats: int) -> tuple[float, int]:
        X = np.ascontiguousarray(X, dtype=np.float32)
        acc = ctypes.c_long()
        ptr = X.ctypes.data_as(ctypes.c_void_p)
        best = min(fn(ptr, X.shape[0], n, mode, ctypes.byref(acc)) for _ in range(repeats))
        return best, acc.value

    run.handle = handle
    return run


def best_time(fn, repeats: int) -> float:
    """Best of ``repeats`` in this thread's CPU time, like the C timings (all single-threaded)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t0)
    return best


def state_sets(tree: TreePolicy, n: int, rng) -> dict[str, np.ndarray]:
    inner = equivalence_states(tree, n_random=0)["leaf interiors"]
    every = inner[rng.integers(0, inner.shape[0], n)]
    return {"random domain": tree.schema.sample(n, random_state=rng), "every leaf": every}


#: Timing modes of the C loop (see _BENCH).
MODES = ("throughput", "latency", "control loop")
#: States of a cache-resident pool: a control loop decides on an observation it just wrote.
POOL = 4096


def c_rows(tree: TreePolicy, sets: dict, repeats: int) -> dict[tuple[str, str, str], float]:
    """ns per decision by (style, state set, mode); n decisions over the set's states.

    Sets named ``... (cached)`` cycle over their first POOL states, the others
    stream every state from memory once.
    """
    out = {}
    for style in ("walk", "nested"):
        run = compile_bench(export_c(tree, style=style))
        for name, X in sets.items():
            n = X.shape[0]
            for pool in (False, True):
                Z = X[:POOL] if pool else X
                want = int(np.resize(tree.predict(Z), n).sum())
                label = f"{name} (cached)" if pool else name
                for code, mode in enumerate(MODES):
                    ns, checksum = run(Z, n, code, repeats)
                    assert checksum == want, "the header disagrees with the tree"
                    out[(style, label, mode)] = ns
    return out


def python_rows(tree: TreePolicy, X: np.ndarray, repeats: int) -> dict[str, tuple[float, float]]:
    """ns per decision: (batched, one state per call)."""
    import onnxruntime as ort

    from xain_verify.model import to_sklearn

    clf = to_sklearn(tree)
    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    sess = ort.InferenceSession(export_onnx(tree), options, providers=["CPUExecutionProvider"])
    one = X[:1]
    singles = 2000
    runners = {
        "TreePolicy.predict": tree.predict,
        "scikit-learn predict": clf.predict,
        "onnxruntime": lambda Z: sess.run(["action"], {"obs": Z})[0],
    }
    want = tree.predict(X)
    out = {}
    for name, f in runners.items():
        assert (np.asarray(f(X)) == want).all(), name
        batch = best_time(lambda f=f: f(X), repeats) / X.shape[0] * 1e9
        single = best_time(lambda f=f: [f(one) for _ in range(singles)], repeats) / singles * 1e9
        out[name] = (batch, single)
    return out


def export_times(tree: TreePolicy, repeats: int) -> dict[str, float]:
    """Library export times (``import onnx``, once per process, is not included)."""
    out = {}
    out["export_c nested"] = best_time(lambda: export_c(tree, style="nested"), repeats)
    out["export_c walk"] = best_time(lambda: export_c(tree, style="walk"), repeats)
    out["export_onnx"] = best_time(lambda: export_onnx(tree), repeats)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--states", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    require_compiler()
    n = 100_000 if args.quick else args.states
    rng = np.random.default_rng(SEED)
    ok = True
    shipped = TreePolicy.load(REPO / "trees/crowdnav/xain.json")
    print(
        f"trees/crowdnav/xain.json: {shipped.node_count} nodes, depth {shipped.max_depth}; {n:,} states"
    )
    sets = state_sets(shipped, n, rng)
    c = c_rows(shipped, sets, args.repeats)
    print(f"\nC header, ns per decision over {n:,} decisions (cc -O2, thread CPU time); (cached): "
          f"cycling over {POOL} states, else every state once from memory:")  # fmt: skip
    print(f"  {'style':<8} {'states':<24} {'throughput':>11} {'latency':>9} {'control loop':>13}")
    labels = [x for name in sets for x in (name, f"{name} (cached)")]
    for style in ("walk", "nested"):
        for name in labels:
            print(
                f"  {style:<8} {name:<24} {c[(style, name, 'throughput')]:>11.1f} "
                f"{c[(style, name, 'latency')]:>9.1f} {c[(style, name, 'control loop')]:>13.1f}"
            )
    faster = min(("walk", "nested"), key=lambda s: c[(s, "every leaf", "latency")])
    print(f"  faster style on this tree (every-leaf latency): {faster}")
    # The target: one decision in a control loop, each of the 1,000,000 states fresh.
    worst = max(c[(DEFAULT_STYLE, name, "control loop")] for name in sets)
    target = worst <= 200
    ok &= target
    print(f"  target <= 200 ns a decision ({DEFAULT_STYLE}, the default; control loop over "
          f"{n:,} distinct states, worse set): {worst:.1f} ns, "
          f"{'met' if target else 'MISSED'}")  # fmt: skip

    py = python_rows(shipped, sets["random domain"], args.repeats)
    base = c[(DEFAULT_STYLE, "random domain", "throughput")]
    base1 = c[(DEFAULT_STYLE, "random domain", "latency")]
    print(
        f"\nns per decision on the random domain states, and ratio to the C header ({DEFAULT_STYLE}):"
    )
    print(f"  {'runner':<22} {'batched':>11} {'x C':>8} {'one state':>12} {'x C':>8}")
    print(
        f"  {'C header (' + DEFAULT_STYLE + ')':<22} {base:>11.1f} {1:>8.1f} {base1:>12.1f} {1:>8.1f}"
    )
    for name, (batch, single) in py.items():
        print(
            f"  {name:<22} {batch:>11.1f} {batch / base:>8.1f} {single:>12.0f} {single / base1:>8.0f}"
        )

    big = make_tree(10_000, seed=SEED)
    print(f"\nexport of a {big.node_count:,}-node tree (depth {big.max_depth}), seconds:")
    times = export_times(big, args.repeats)
    for name, s in times.items():
        print(f"  {name:<32} {s:.3f}")
    slowest = max(times.values())
    ok &= slowest <= 1.0
    print(f"  target <= 1 s: {slowest:.3f} s, {'met' if slowest <= 1.0 else 'MISSED'}")

    if not args.quick:
        print("\nstyles by tree size, latency in ns per decision, every leaf (cached / streamed):")
        trees = [(p, TreePolicy.load(REPO / p)) for p in (
            "trees/crowdnav/mviper.json", "trees/crowdnav/xain.json",
            "trees/crowdnav/oscillation.json", "trees/warehouse/xain_all.json")]  # fmt: skip
        for path, tree in [*trees, ("benchmark 20k tree", big)]:
            cs = c_rows(tree, {"every leaf": state_sets(tree, n, rng)["every leaf"]}, args.repeats)
            cells = "  ".join(
                f"{s} {cs[(s, 'every leaf (cached)', 'latency')]:.1f} / "
                f"{cs[(s, 'every leaf', 'latency')]:.1f}"
                for s in ("walk", "nested")
            )
            print(f"  {path:<32} {tree.node_count:>6} nodes  {cells}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
