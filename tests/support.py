"""Shared builders for the test suite: the one module tests import helpers from.

Test modules never import each other; whatever two of them share lives here.
``pyproject.toml`` puts ``tests/`` on ``sys.path`` (pytest's ``pythonpath``),
so any test file, in any ``tests/<package>/`` folder, does ``from support
import ...``. Fixtures stay in ``tests/conftest.py``.

Sections: the CLI and the repository (:data:`REPO`, :func:`run_cli`); small
trees (:func:`small_tree`, :func:`alternating_tree`); the fast-vs-pybullet
backend comparison; a minimal scenario (:data:`BASE_SCENARIO`); and the tiny
schema (``tests/data/verify_tiny.toml``, every state enumerable) with its
brute-force evaluator and hypothesis strategies for trees, conditions and
repairable specs.
"""

import itertools
import json
import subprocess
import sys
from decimal import Decimal, getcontext
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

from xain_verify import TreePolicy, load_schema
from xain_verify.verify import lang, load_spec

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"


# ----------------------------------------------------------------------------- CLI, trees


def run_cli(*args, cwd=None):
    """Run the real console entry point in a subprocess; return (code, stdout, stderr)."""
    proc = subprocess.run(
        [sys.executable, "-m", "xain_verify", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )
    return proc.returncode, proc.stdout, proc.stderr


def small_tree(schema, **overrides) -> TreePolicy:
    """Three nodes: goal_dist <= 1.5 ? stop : forward."""
    arrays = dict(
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[0, -1, -1],
        threshold=[1.5, 0.0, 0.0],
        action=[-1, 3, 2],
    )
    arrays.update(overrides)
    return TreePolicy(schema=schema, **arrays)


def assert_backends_agree(make_env, actions, *, seed: int, info_keys=("pose",)) -> None:
    """Run ``actions`` from ``reset(seed)`` on the fast and the pybullet backend and compare.

    Episodes restart at their end. Events must be equal and include a collision (the
    verdict is exercised); ``info_keys`` equal at every step; goal features exact; scans
    within 1 cm on all but a few grazing beams; the t grid equal on 95% of the steps.
    """
    runs = {}
    for backend in ("fast", "pybullet"):
        env = make_env(backend)
        obs, info = env.reset(seed=seed)
        seq = [(obs, info, None)]
        for a in actions:
            obs, _, term, trunc, info = env.step(int(a))
            seq.append((obs, info, info["event"]))
            if term or trunc:
                obs, info = env.reset()
                seq.append((obs, info, "reset"))
        grid = env.unwrapped.schema.grid
        env.close()
        runs[backend] = seq
    fast, ref = runs["fast"], runs["pybullet"]
    assert [e for *_, e in fast] == [e for *_, e in ref]
    assert any(e == "collision" for *_, e in fast)
    same = 0
    for (o_fast, i_fast, _), (o_ref, i_ref, _) in zip(fast, ref, strict=True):
        for key in info_keys:
            assert np.array_equal(i_fast[key], i_ref[key]), key
        assert np.array_equal(o_fast[:3], o_ref[:3])
        assert np.mean(np.abs(i_fast["scan"] - i_ref["scan"]) < 0.01) > 0.98
        same += np.array_equal(o_fast[grid.indices(0)], o_ref[grid.indices(0)])
    assert same >= 0.95 * len(fast)


def alternating_tree():
    """Rotate-right after a rotate-left and rotate-left otherwise: LRLRL..."""
    return TreePolicy(
        schema="crowdnav",
        left=[1, -1, -1],
        right=[2, -1, -1],
        feature=[2, 0, 0],
        threshold=[1.5, 0, 0],
        action=[0, 5, 1],
    )


# ----------------------------------------------------------------------------- scenarios

#: A valid minimal scenario (arena, start, goal); tests append tables to make it bad.
BASE_SCENARIO = """
[arena]
size = [10.0, 10.0]
[start]
x = 0.0
y = 0.0
[goal]
x = 3.0
y = 0.0
"""


# ----------------------------------------------------------------------------- the tiny schema

SCHEMA_PATH = DATA / "verify_tiny.toml"
SCHEMA = load_schema(SCHEMA_PATH)
ULP = 2.0**-23
N_F = SCHEMA.n_features
getcontext().prec = 60


def _all_states() -> np.ndarray:
    g = SCHEMA.grid
    cells = ((np.arange(2**g.size)[:, None] >> np.arange(g.size)) & 1).astype(np.float64)
    modes = np.arange(3, dtype=np.float64)
    rs = 1.0 + ULP * np.arange(9)
    m, r, c = np.meshgrid(modes, rs, np.arange(cells.shape[0]), indexing="ij")
    X = np.zeros((m.size, N_F))
    X[:, 0] = m.ravel()
    X[:, 1] = r.ravel()
    X[:, 2:] = cells[c.ravel()]
    return X.astype(np.float32)


STATES = _all_states()


def exact(q: float | Fraction) -> str:
    """The exact decimal of a dyadic rational (so the spec reads the same number)."""
    q = Fraction(q)
    d = Decimal(q.numerator) / Decimal(q.denominator)
    assert Fraction(d) == q
    s = format(d, "f")
    return s if "." in s else s + ".0"


# ----------------------------------------------------------------------------- brute force


def np_eval(ir, X):
    """Vectorised float64 evaluation (exact here: dyadic constants with few bits)."""
    n = X.shape[0]
    match ir:
        case lang.Const(value):
            return np.full(n, float(value))
        case lang.Var(i):
            return X[:, i].astype(np.float64)
        case lang.Add(terms):
            return sum((np_eval(t, X) for t in terms), np.zeros(n))
        case lang.Mul(a, b):
            return np_eval(a, X) * np_eval(b, X)
        case lang.Div(a, d):
            return np_eval(a, X) / float(d)
        case lang.Abs(a):
            return np.abs(np_eval(a, X))
        case lang.Moving(chains):
            out = np.zeros(n)
            for chain in chains:
                for a, b in itertools.pairwise(chain):
                    out += X[:, a] != X[:, b]
            return out
        case lang.Cmp(op, a, b):
            a, b = np_eval(a, X), np_eval(b, X)
            return {"<": a < b, "<=": a <= b, "==": a == b, "!=": a != b, ">": a > b, ">=": a >= b}[
                op
            ]
        case lang.And(values):
            return np.logical_and.reduce([np_eval(v, X) for v in values])
        case lang.Or(values):
            return np.logical_or.reduce([np_eval(v, X) for v in values])
        case lang.Not(a):
            return ~np_eval(a, X)
        case lang.BoolConst(value):
            return np.full(n, value)
    raise TypeError(ir)


def brute_force(tree, bound) -> list[int]:
    cond = np_eval(bound.condition, STATES)
    leaves = tree.apply(STATES)
    bad = cond & np.isin(tree.action[leaves], sorted(bound.forbidden))
    return sorted(set(leaves[bad].tolist()))


# ----------------------------------------------------------------------------- strategies

# Beyond the float32 range: float32(t) overflows to +-inf, one side is unreachable.
HUGE_T = [-1e39, 1e39, -3.5e38, 3.5e38]
BINARY_T = [-0.5, 0.0, 0.5, 1.0, 1.0 - 2**-30, 1.5, 2.0**-40, *HUGE_T]
MODE_T = [-1.0, 0.0, 0.5, 1.0, 1.0 - 2**-30, 1.5, 2.0, 1.0 + 2**-30, *HUGE_T]
# On float32 values, halfway between two, and just below one (float32(t) > t).
REAL_T = (
    [1.0 + k * ULP for k in range(-1, 10)]
    + [1.0 + (k + 0.5) * ULP for k in range(-1, 9)]
    + [1.0 + k * ULP - 2**-40 for k in range(0, 9)]
    + HUGE_T
)


@st.composite
def trees(draw):
    left, right, feature, threshold, action = [], [], [], [], []

    def node(depth):
        i = len(left)
        left.append(-1)
        right.append(-1)
        if depth >= 5 or draw(st.integers(0, 9)) < 2 + depth:
            feature.append(-1)
            threshold.append(0.0)
            action.append(draw(st.integers(0, SCHEMA.n_actions - 1)))
            return i
        f = draw(st.integers(0, N_F - 1))
        pool = MODE_T if f == 0 else REAL_T if f == 1 else BINARY_T
        feature.append(f)
        threshold.append(draw(st.sampled_from(pool)))
        action.append(-1)
        left[i] = node(depth + 1)
        right[i] = node(depth + 1)
        return i

    node(0)
    return TreePolicy(
        schema=SCHEMA, left=left, right=right, feature=feature, threshold=threshold, action=action
    )


OPS = st.sampled_from(["<", "<=", "==", "!=", ">", ">="])
FRAME = st.sampled_from(["t", "t-1", "t-2", ":"])
IDX = st.sampled_from(["0", "1", "0..1", ":"])
REAL_C = st.integers(-4, 20).map(lambda j: exact(1 + j * 2**-24))
SMALL_C = st.integers(0, 20).map(lambda j: exact(j * 2**-24))


def _cells(frame, r, c):
    return f"occ[{frame}][{r}][{c}]"


ATOMS = st.one_of(
    st.builds(lambda op, k: f"moving_cells {op} {k}", OPS, st.integers(0, 6)),
    st.builds(
        lambda r, c, op, k: f"moving({_cells(':', r, c)}) {op} {k}",
        IDX,
        IDX,
        OPS,
        st.integers(0, 3),
    ),
    st.builds(
        lambda f, r, c, op, k: f"count({_cells(f, r, c)}) {op} {k}",
        FRAME,
        IDX,
        IDX,
        OPS,
        st.integers(0, 4),
    ),
    st.builds(
        lambda fn, f, r, c: f"{fn}({_cells(f, r, c)})",
        st.sampled_from(["any", "all", "none"]),
        FRAME,
        IDX,
        IDX,
    ),
    st.builds(
        lambda f, r, c, b: f"{_cells(f, r, c)} == {b}",
        st.sampled_from(["t", "t-1", "t-2"]),
        st.sampled_from("01"),
        st.sampled_from("01"),
        st.sampled_from("01"),
    ),
    st.builds(lambda op, k: f"mode {op} {k}", OPS, st.sampled_from(["0", "1", "2", "0.5", "3"])),
    st.just("mode in {stop, forward}"),
    st.builds(lambda op, c: f"r {op} {c}", OPS, REAL_C),
    st.builds(lambda c, op, d: f"abs(r - {c}) {op} {d}", REAL_C, OPS, SMALL_C),
    # Relational: left to z3 by the intervals.
    st.builds(
        lambda a, op, c: f"{a} * r + mode {op} {c}", st.sampled_from(["1", "2", "-1"]), OPS, REAL_C
    ),
    st.builds(lambda op, c: f"r + count(occ[t][0][:]) {op} {c}", OPS, REAL_C),
    # float32 lattice: r + r is a multiple of 2**-23 (an odd multiple of 2**-24 is UNSAT).
    st.builds(lambda op, c: f"r + 2 * r - moving_cells {op} {c}", OPS, REAL_C),
    st.builds(lambda op, c: f"3 * r - mode {op} {c}", OPS, SMALL_C),
    # Products: left to z3 and its float32 portfolio.
    st.builds(lambda op, c: f"r * mode {op} {c}", OPS, REAL_C),
    # Constants beyond the float32 range.
    st.builds(lambda op, c: f"r {op} {c}", OPS, st.sampled_from(["1e39", "-1e39", "3.5e38"])),
    # Integer-linear with unit coefficients of both signs (every total in range is reached).
    st.builds(
        lambda f, op, k: f"count(occ[{f}][:][0]) - count(occ[t-1][:][1]) + mode {op} {k}",
        st.sampled_from(["t", "t-2"]),
        OPS,
        st.integers(-2, 4),
    ),
    # Integer-linear with a non-unit coefficient.
    st.builds(
        lambda op, k: f"2 * mode - count(occ[t][:][0]) + occ[t-1][1][1] {op} {k}",
        OPS,
        st.integers(-2, 4),
    ),
)

CONDITIONS = st.recursive(
    ATOMS,
    lambda inner: st.one_of(
        st.builds(lambda a, b: f"({a}) and ({b})", inner, inner),
        st.builds(lambda a, b: f"({a}) or ({b})", inner, inner),
        st.builds(lambda a: f"not ({a})", inner),
    ),
    max_leaves=5,
)


# ----------------------------------------------------------------------------- repairable specs

ACTIONS = SCHEMA.action_names
REPAIR_FORBIDDEN = st.sampled_from(
    ["{stop}", "tagged(forward)", "{rotate-left, stop}", "actions - {stop}"]
)


@st.composite
def repair_specs(draw, n_max=1):
    out = []
    for k in range(draw(st.integers(1, n_max))):
        forbidden = draw(REPAIR_FORBIDDEN)
        condition = draw(CONDITIONS)
        rules = []
        for _ in range(draw(st.integers(1, 3))):
            rules.append((draw(CONDITIONS), draw(st.sets(st.integers(0, 3), min_size=1))))
        last_catch_all = draw(st.booleans()) or k == 0
        out.append((condition, forbidden, rules, last_catch_all))
    return out


def write_repair_spec(tmp_path, k, condition, forbidden, rules, last_catch_all):
    allowed = [a for a in range(len(ACTIONS)) if a not in _forbidden_set(forbidden)]
    text = (
        f'name = "random{k}"\ndescription = "d"\nschemas = ["verify-tiny"]\n'
        f"condition = '{condition}'\nforbidden = '{forbidden}'\n\n[repair]\n"
    )
    for n, (guard, acts) in enumerate(rules):
        acts = [allowed[a % len(allowed)] for a in sorted(acts)]
        when = "true" if last_catch_all and n == len(rules) - 1 else guard
        names = ", ".join(ACTIONS[a] for a in sorted(set(acts)))
        text += f"\n[[repair.rules]]\nwhen = '{when}'\naction = '{{{names}}}'\n"
    p = tmp_path / f"random{k}.toml"
    p.write_text(text)
    return load_spec(p)


def _forbidden_set(forbidden: str) -> set[int]:
    node, src = lang.parse(forbidden)
    return set(lang.bind(node, src, SCHEMA, {}, kind="actions"))


# ----------------------------------------------------------------------------- deploy (C, ONNX)
TWO_ACTIONS = DATA / "deploy_two_actions.toml"


def _find_compiler():
    from xain_verify.deploy._compile import find_compiler

    return find_compiler()


needs_cc = pytest.mark.skipif(
    _find_compiler() is None, reason="no C compiler ($CC, cc, gcc, clang)"
)


def shipped_trees() -> list[Path]:
    """Every tree file under trees/crowdnav and trees/warehouse (other JSON files skipped)."""
    paths = sorted([*REPO.glob("trees/crowdnav/*.json"), *REPO.glob("trees/warehouse/*.json")])
    return [p for p in paths if json.loads(p.read_text()).get("format") == "xain-tree"]


def _threshold(rng, schema, f: int) -> float:
    """A threshold of the kinds that break rounded exports."""
    lo, hi = float(schema.low[f]), float(schema.high[f])
    kind = rng.integers(10)
    if schema.integral[f]:
        return (
            float(rng.integers(int(lo), int(hi) + 1)) - 0.5
            if kind < 8
            else float(rng.uniform(lo, hi))
        )
    x = float(rng.uniform(lo, hi))
    x32 = float(np.float32(x))
    if kind == 0:
        return x32  # exactly a float32
    if kind == 1:
        return float(np.nextafter(x32, np.inf))  # just above a float32 (float64 step)
    if kind == 2:
        return float(np.nextafter(x32, -np.inf))  # just below one
    if kind == 3:
        return [-0.0, 0.0, 1e-45, -1e-45, 1e-40, 1e300, -1e300, 3.4028235e38][rng.integers(8)]
    return x  # the common case: between two float32 values


def grow_splits(rng, n_features: int, n_leaves: int, pick_threshold):
    """Node arrays of a random tree grown leaf by leaf to ``n_leaves`` leaves.

    Each step splits a random open leaf on a random feature ``f`` at
    ``pick_threshold(rng, f)``. Returns ``(left, right, feature, threshold)``
    lists; the caller draws the leaves' actions.
    """
    left, right, feature, threshold = [-1], [-1], [-1], [0.0]
    open_ = [0]
    while len(open_) < n_leaves:
        n = open_.pop(int(rng.integers(len(open_))))
        f = int(rng.integers(n_features))
        feature[n], threshold[n] = f, pick_threshold(rng, f)
        for side in (left, right):
            side[n] = len(left)
            open_.append(len(left))
            left.append(-1)
            right.append(-1)
            feature.append(-1)
            threshold.append(0.0)
    return left, right, feature, threshold


def random_tree(schema, n_internal: int, *, seed: int, max_depth: int = 60) -> TreePolicy:
    """A random tree of ``2 * n_internal + 1`` nodes (leaves split at random, depth capped)."""
    rng = np.random.default_rng(seed)
    left, right, depth = [-1], [-1], [0]
    open_leaves = [0]
    for _ in range(n_internal):
        i = int(rng.integers(len(open_leaves)))
        node = open_leaves[i]
        open_leaves[i] = open_leaves[-1]
        open_leaves.pop()
        k = len(left)
        left[node], right[node] = k, k + 1
        left += [-1, -1]
        right += [-1, -1]
        depth += [depth[node] + 1] * 2
        open_leaves += [c for c in (k, k + 1) if depth[c] < max_depth]
        if not open_leaves:
            break
    n = len(left)
    left, right = np.array(left), np.array(right)
    leaf = left == -1
    feature = np.where(leaf, -1, rng.integers(0, schema.n_features, n))
    threshold = np.array(
        [0.0 if leaf[i] else _threshold(rng, schema, int(feature[i])) for i in range(n)]
    )
    action = np.where(leaf, rng.integers(0, schema.n_actions, n), -1)
    return TreePolicy(
        schema=schema, left=left, right=right, feature=feature, threshold=threshold,
        action=action, provenance={"method": "random", "seed": seed},
    )  # fmt: skip


def cli(capsys, *args) -> tuple[int, str, str]:
    """Run the CLI's entry point in this process (cheaper than a subprocess): (code, out, err)."""
    from xain_verify.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def two_action_schema():
    """A two-action schema whose names hold a comment end and a trigraph."""
    from xain_verify import load_schema

    return load_schema(TWO_ACTIONS)
