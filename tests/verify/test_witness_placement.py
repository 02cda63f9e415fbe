"""Witnesses sit inside the violating region, not on its edges (issue 23, item 8).

A witness is built at the centre of its box (:meth:`Program.centre`: float32
nearest the midpoint on real features, the integer below it on integral ones),
except on the variables an active atom must set; it is still replayed through
the tree's float32 predict and evaluated exactly (the engine raises otherwise).
"""

import numpy as np
import pytest

from xain_verify import TreePolicy, load_schema
from xain_verify.verify import check, default_specs, domain_bounds, load_spec
from xain_verify.verify._intervals import Program
from xain_verify.verify.lang import evaluate

MVIPER = "trees/crowdnav/mviper.json"
SCHEMA = load_schema("crowdnav")


@pytest.fixture(scope="module")
def report():
    tree = TreePolicy.load(MVIPER)
    return tree, check(tree, default_specs("crowdnav"))


def test_no_witness_sits_on_the_assumes_edge(report):
    _, rep = report
    edge = np.float32(0.3)  # goal_dist > 0.3: the smallest float32 above is float32(0.3)
    n = 0
    for r in rep.trees[0].results:
        for v in r.violations:
            n += 1
            assert v.witness[0] != edge, (r.name, v.leaf)
    assert n > 300


def test_witnesses_are_box_centres_off_the_condition(report):
    """On a feature the spec does not read, the witness is the centre of the leaf's
    box within the domain: inside it, and strictly inside where the box is wide."""
    tree, rep = report
    dlo, dhi = domain_bounds(tree.schema)
    boxes = tree.leaf_boxes(domain=True)
    row = {int(k): i for i, k in enumerate(boxes.leaves.tolist())}
    for r in rep.trees[0].results:
        if r.name != "collision":  # reads cells and (its assume) goal_dist > 0.3
            continue
        for v in r.violations:
            lo, hi = boxes.low[row[v.leaf]].copy(), boxes.high[row[v.leaf]]
            lo[0] = max(lo[0], np.float32(0.3))  # the assume's bound, folded into the box
            for f in (0, 1):  # goal_dist (bounded by the assume) and goal_bearing (free)
                x = np.float64(v.witness[f])
                assert lo[f] <= x <= hi[f]
                mid = np.float32(lo[f] / 2 + hi[f] / 2)
                assert x == mid, (v.leaf, f, lo[f], hi[f], x)
                if np.float32(hi[f]) > np.nextafter(np.float32(lo[f]), np.float32(np.inf)):
                    assert lo[f] < x < hi[f]
            assert np.all((dlo <= v.witness) & (v.witness <= dhi))


def test_witness_satisfies_the_condition_exactly_and_reaches_its_leaf(report):
    tree, rep = report
    for r in rep.trees[0].results:
        bound = load_spec(r.name).bind(tree.schema)
        for v in r.violations:
            assert int(tree.apply(v.witness[None])[0]) == v.leaf
            assert evaluate(bound.condition, v.witness.astype(np.float32))


@pytest.mark.parametrize(
    ("lo", "hi", "want"),
    [
        ([0.0, 0.0, 0.0], [1.0, 1.0, 10.0], [0.5, 0.5, 5.0]),
        (
            [0.30000001192092896, -1.0, 3.0],
            [0.30000001192092896, 1.0, 3.0],
            [0.30000001192092896, 0.0, 3.0],
        ),
        (
            [-3.4028234663852886e38, -np.inf, 0.0],
            [3.4028234663852886e38, np.inf, 9.0],
            [0.0, 0.0, 4.0],
        ),
        ([1.0, -np.inf, 2.0], [np.inf, -2.0, 3.0], [1.0, -2.0, 2.0]),
    ],
)
def test_centre(lo, hi, want):
    """Real features 0, 1 and integral feature 2 of crowdnav: float32 midpoints, the
    integer below, no overflow at FLT_MAX, a finite end when the other is infinite."""
    program = Program(load_spec("collision").bind(SCHEMA).condition, SCHEMA)
    out = program.centre(np.array([lo]), np.array([hi]), cols=[0, 1, 2])[0]
    assert out.tolist() == [float(np.float32(w)) for w in want]
    assert np.all((np.array(lo) <= out) & (out <= np.array(hi)))


def test_centre_is_a_float32_value_inside_odd_boxes():
    rng = np.random.default_rng(27_100)
    lo = np.sort(rng.uniform(-5, 5, (500, 2)).astype(np.float32).astype(np.float64), axis=1)
    a, b = lo[:, 0], lo[:, 1]
    program = Program(load_spec("collision").bind(SCHEMA).condition, SCHEMA)
    out = program.centre(np.stack([a, a], 1), np.stack([b, b], 1), cols=[0, 1])
    assert np.all(out.astype(np.float32).astype(np.float64) == out)
    assert np.all((a[:, None] <= out) & (out <= b[:, None]))
