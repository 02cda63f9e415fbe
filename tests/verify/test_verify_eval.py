"""The vectorised exact evaluator equals the reference evaluator, state by state.

``lang.evaluate`` (plain Python, Fractions, one state) is the reference;
``lang.evaluate_batch`` (numpy, float64 with error bounds, exact where they
leave a comparison open) must give the same answer on every row.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import CONDITIONS, SCHEMA, ULP

from xain_verify import load_schema
from xain_verify.verify import lang


def bind(text, schema, params=None):
    node, src = lang.parse(text)
    return lang.bind(node, src, schema, params or {})


def reference(ir, X):
    return np.array([bool(lang.evaluate(ir, x)) for x in X], dtype=bool)


# float32 values of r: its 9 domain values (where the conditions' constants sit), and
# arbitrary float32 values (subnormal, huge, negative) as bit patterns.
R_VALUES = st.one_of(
    st.integers(-1, 9).map(lambda k: 1.0 + k * ULP),
    st.integers(0, 2**31 - 1)
    .map(lambda b: float(np.array(b, np.int32).view(np.float32)))
    .filter(np.isfinite),
)


@st.composite
def states(draw):
    n = draw(st.integers(1, 40))
    X = np.zeros((n, SCHEMA.n_features), dtype=np.float32)
    for row in range(n):
        X[row, 0] = draw(st.integers(0, 2))
        X[row, 1] = draw(R_VALUES) * draw(st.sampled_from([1.0, -1.0]))
        X[row, 2:] = draw(st.lists(st.integers(0, 1), min_size=12, max_size=12))
    return X


@settings(max_examples=300, deadline=None)
@given(condition=CONDITIONS, X=states())
def test_batch_equals_reference_on_random_witnesses(condition, X):
    ir = bind(condition, SCHEMA)
    assert np.array_equal(lang.evaluate_batch(ir, X), reference(ir, X)), condition


@pytest.mark.parametrize(
    "condition",
    [
        # float64 would round each of these; exact rationals do not.
        "goal_dist + 0.00000000000000000001 > goal_dist",
        "goal_dist * 0.1 * 10 == goal_dist",
        "goal_dist / 3 * 3 == goal_dist",
        "goal_dist + goal_bearing - goal_bearing == goal_dist",
        "goal_dist * goal_bearing * 1e30 * 1e-30 == goal_bearing * goal_dist",
        "goal_dist == 0.1 or goal_dist != 0.1",
        "abs(goal_bearing) >= 0 and moving_cells >= 0",
    ],
)
def test_batch_is_exact_where_float64_rounds(condition):
    schema = load_schema("crowdnav")
    rng = np.random.default_rng(0)
    X = schema.sample(200, random_state=rng).astype(np.float32)
    X[:50, 0] = np.float32(0.1)
    X[50:60, 0] = np.float32(1e-38)  # tiny values: products underflow in float64
    ir = bind(condition, schema)
    got = lang.evaluate_batch(ir, X)
    assert got.all()
    assert np.array_equal(got, reference(ir, X))


def test_batch_on_shipped_specs_equals_reference(crowdnav):
    from xain_verify.verify import available_specs, load_spec

    rng = np.random.default_rng(1)
    X = crowdnav.sample(500, random_state=rng).astype(np.float32)
    g = crowdnav.grid
    X[:250, g.indices(1).ravel()] = X[:250, g.indices(0).ravel()]  # still scenes
    X[:250, g.indices(2).ravel()] = X[:250, g.indices(0).ravel()]
    X[:100, 1] = np.float32(0.2)  # on the goal-ahead-idle bound
    X[100:200, 0] = np.float32(0.5)
    for name in available_specs():
        spec = load_spec(name)
        if crowdnav.name not in spec.schemas:
            continue
        ir = spec.bind(crowdnav).condition
        assert np.array_equal(lang.evaluate_batch(ir, X), reference(ir, X)), name
