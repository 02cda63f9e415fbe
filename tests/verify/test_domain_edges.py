"""Differential test at the edges of the domain.

Random trees split ``goal_dist``, ``goal_bearing`` and ``prev_action`` next to
the ends of their domains (midpoints between the edge float32 and its
neighbour, the edge itself, just outside it); random spec conditions bound the
same features by constants near the edges. The checker's violating leaves
must equal a brute-force oracle, and every witness must be a domain state
that replays through ``predict`` and satisfies the condition.

The oracle is exact: leaf boxes and the condition's bounds are intervals whose
ends are float32 floors or ceilings of thresholds, constants or domain ends,
so a leaf is violating iff some state built from those candidate values is.
"""

import itertools
import operator
from fractions import Fraction

import numpy as np
import pytest

from xain_verify import TreePolicy, _float32, load_schema
from xain_verify.verify import check, domain_bounds, load_spec, specs_dir

SCHEMA = load_schema("crowdnav")
# What the env emits: the float32 cast of each bound (independent of the checker's code).
LO = SCHEMA.low.astype(np.float32).astype(np.float64)
HI = SCHEMA.high.astype(np.float32).astype(np.float64)
DIST, BEARING, PREV = 0, 1, 2
STOP = SCHEMA.actions_with_tag("stop")
OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


def edge_values(i):
    """float32 values at and next to both ends of feature i's domain, inside and out."""
    out = set()
    for end in (LO[i], HI[i]):
        v = np.float32(end)
        for _ in range(3):
            out.add(float(v))
            v = _float32.next_up(v)
        v = np.float32(end)
        for _ in range(3):
            out.add(float(v))
            v = _float32.next_down(v)
    return sorted(out)


def thresholds(i):
    """Split points near the edges: midpoints between neighbours, the values themselves."""
    if i == PREV:
        return [-0.5, 0.5, 8.5, 9.0, 9.5]
    v = edge_values(i)
    return v + [(a + b) / 2 for a, b in itertools.pairwise(v)]


def constants(i):
    """Spec constants near the edges, as exact decimal strings (the spec reads them exactly)."""
    if i == PREV:
        return ["0", "1", "8", "9", "9.5", "-1"]
    out = {repr(v) for v in edge_values(i)}
    out |= {"3.14159265", "3.1415926535897932", "-3.14159265", "3.1415927", "-3.1415927"}
    out |= {"20", "19.999999", "20.000001", "0", "0.0000001", "-0.0000001"}
    return sorted(out)


def random_tree(rng, depth=4):
    left, right, feature, threshold, action = [], [], [], [], []

    def grow(d):
        node = len(left)
        for a in (left, right, feature, threshold, action):
            a.append(-1)
        threshold[node] = 0.0
        if d == 0 or rng.random() < 0.15:
            action[node] = int(rng.choice([STOP[0], 2, 5]))
            return node
        f = int(rng.choice([DIST, BEARING, PREV]))
        feature[node], threshold[node] = f, float(rng.choice(thresholds(f)))
        left[node] = grow(d - 1)
        right[node] = grow(d - 1)
        return node

    grow(depth)
    return TreePolicy(
        schema=SCHEMA, left=left, right=right, feature=feature, threshold=threshold, action=action
    )


def random_condition(rng):
    """A disjunction of conjunctions of bounds; returned as text and as atoms."""
    names = {DIST: "goal_dist", BEARING: "goal_bearing", PREV: "prev_action"}
    disjuncts = []
    for _ in range(int(rng.integers(1, 3))):
        atoms = []
        for _ in range(int(rng.integers(1, 3))):
            f = int(rng.choice([DIST, BEARING, PREV]))
            atoms.append((f, str(rng.choice(list(OPS))), str(rng.choice(constants(f)))))
        disjuncts.append(atoms)
    text = " or ".join(
        "(" + " and ".join(f"{names[f]} {op} {c}" for f, op, c in atoms) + ")"
        for atoms in disjuncts
    )
    return text, disjuncts


def holds(disjuncts, x):
    return any(
        all(OPS[op](Fraction(float(x[f])), Fraction(c)) for f, op, c in atoms)
        for atoms in disjuncts
    )


def candidates(i, tree, disjuncts):
    """Every value an end of a leaf box, of a bound or of the domain can take, in the domain."""
    if i == PREV:
        return np.arange(int(LO[i]), int(HI[i]) + 1, dtype=np.float64)
    vals = {LO[i], HI[i]}
    for t in tree.threshold[tree.feature == i]:
        f = float(_float32.floor_array(np.array([t]))[0])
        vals |= {f, float(_float32.next_up(f))}
    for atoms in disjuncts:
        for f, _, c in atoms:
            if f == i:
                q = Fraction(c)
                vals |= {_float32.floor(q), _float32.ceil(q), _float32.below(q), _float32.above(q)}
    vals = np.array(sorted(vals))
    return vals[(vals >= LO[i]) & (vals <= HI[i])]


def oracle(tree, disjuncts):
    grid = itertools.product(*(candidates(i, tree, disjuncts) for i in (DIST, BEARING, PREV)))
    pts = np.array(list(grid))
    X = np.zeros((len(pts), SCHEMA.n_features), np.float32)
    X[:, :3] = pts
    keep = np.array([holds(disjuncts, x) for x in X], bool)
    X = X[keep]
    if not len(X):
        return set()
    leaves, actions = tree.apply(X), tree.predict(X)
    return set(leaves[np.isin(actions, STOP)].tolist())


def spec_file(tmp_path, k, text):
    p = tmp_path / f"edge{k}.toml"
    p.write_text(
        f'name = "edge{k}"\ndescription = "d"\nschemas = ["crowdnav"]\n'
        f'condition = "{text}"\nforbidden = "tagged(stop)"\n'
    )
    return load_spec(p)


def run_case(tmp_path, seed):
    rng = np.random.default_rng(seed)
    tree = random_tree(rng)
    text, disjuncts = random_condition(rng)
    spec = spec_file(tmp_path, seed, text)
    expected = oracle(tree, disjuncts)
    for solver_only in (False, True):
        report = check([tree], [spec], solver_only=solver_only, timeout=30)
        (result,) = report.trees[0].results
        assert not result.undecided, (seed, text)
        got = {v.leaf for v in result.violations}
        assert got == expected, (seed, text, solver_only)
        for v in result.violations:
            w = np.asarray(v.witness, np.float32)
            assert ((w >= LO) & (w <= HI)).all(), (seed, text)  # a domain state
            assert tree.apply(w[None])[0] == v.leaf and tree.predict(w[None])[0] in STOP
            assert holds(disjuncts, w), (seed, text, w[:3])
    return expected


def test_the_oracle_domain_is_the_checkers():
    lo, hi = domain_bounds(SCHEMA)
    assert np.array_equal(lo, LO) and np.array_equal(hi, HI)


def test_edge_witnesses_replay_and_match_the_oracle(tmp_path):
    violated = sum(bool(run_case(tmp_path, seed)) for seed in range(25))
    assert violated >= 5  # the cases are not all trivially certified


@pytest.mark.slow
def test_edge_witnesses_replay_and_match_the_oracle_long(tmp_path):
    for seed in range(25, 400):
        run_case(tmp_path, seed)


def test_witness_at_each_real_edge(tmp_path):
    """A leaf reachable only at one end of a real feature: the witness sits exactly there."""
    # The schema's edges, without the shipped specs' domain constraint (assume goal_dist > 0.3).
    text = (specs_dir() / "freezing.toml").read_text()
    spec = tmp_path / "freezing.toml"
    spec.write_text("\n".join(x for x in text.splitlines() if not x.startswith("assume")))
    for i in (DIST, BEARING):
        for end, side in ((LO[i], "low"), (HI[i], "high")):
            inside = float(_float32.next_up(end) if side == "low" else _float32.next_down(end))
            t = (end + inside) / 2
            stop_left = side == "low"
            tree = TreePolicy(
                schema=SCHEMA,
                left=[1, -1, -1],
                right=[2, -1, -1],
                feature=[i, -1, -1],
                threshold=[t, 0.0, 0.0],
                action=[-1, STOP[0] if stop_left else 2, 2 if stop_left else STOP[0]],
            )
            for solver_only in (False, True):
                (r,) = check([tree], [spec], solver_only=solver_only).trees[0].results
                (v,) = r.violations
                w = np.asarray(v.witness, np.float32)
                assert float(w[i]) == end, (i, side)
                assert tree.predict(w[None])[0] == STOP[0]
