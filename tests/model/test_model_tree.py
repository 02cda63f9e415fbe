import json
import time

import numpy as np
import pytest
from support import small_tree

from xain_verify import InputError, TreePolicy
from xain_verify._limits import MAX_DEPTH
from xain_verify.model import float32_floor, from_sklearn, to_sklearn


def boundary_states(policy, base):
    """For every internal node: the state at its threshold's float32 neighbours."""
    internal = np.flatnonzero(~policy.is_leaf)
    t = policy.threshold[internal]
    lo = float32_floor(t)
    candidates = [
        lo,
        np.nextafter(lo, np.float32(np.inf)),
        np.nextafter(lo, np.float32(-np.inf)),
        t.astype(np.float32),
    ]
    states = []
    for values in candidates:
        X = np.repeat(base[None, :], internal.size, axis=0)
        X[np.arange(internal.size), policy.feature[internal]] = values
        states.append(X)
    return np.concatenate(states)


def test_imported_tree_predicts_exactly_as_sklearn(crowdnav, fitted_tree):
    clf, policy = fitted_tree
    rng = np.random.default_rng(1)
    X = crowdnav.sample(100_000, random_state=rng)
    # Real-valued features over a wider range than the domain, too.
    X[:50_000, :3] = rng.normal(scale=10, size=(50_000, 3)).astype(np.float32)
    assert np.array_equal(policy.predict(X), clf.predict(X))
    assert np.array_equal(policy.apply(X), clf.apply(X))


def test_imported_tree_agrees_on_every_threshold_boundary(crowdnav, fitted_tree):
    clf, policy = fitted_tree
    base = crowdnav.sample(8, random_state=2)
    X = np.concatenate([boundary_states(policy, b) for b in base])
    assert X.shape[0] > 8 * 4 * 300
    assert np.array_equal(policy.apply(X), clf.apply(X))
    assert np.array_equal(policy.predict(X), clf.predict(X))


def test_thresholds_just_above_a_float32_value_route_like_sklearn(crowdnav):
    # t lies strictly between two float32 values, nearer the upper one:
    # float32(t) > t, so x = float32(t) must go right.
    x32 = np.float32(1.1)
    t = float(x32) - 1e-9
    assert float(x32) > t and np.float32(t) == x32
    policy = small_tree(crowdnav, threshold=[t, 0.0, 0.0])
    clf = to_sklearn(policy)
    X = np.zeros((3, 213), dtype=np.float32)
    X[:, 0] = [np.nextafter(x32, np.float32(0)), x32, np.nextafter(x32, np.float32(2))]
    assert policy.predict(X).tolist() == [3, 2, 2]
    assert clf.predict(X).tolist() == [3, 2, 2]


def test_leaf_boxes_are_exact(crowdnav, fitted_tree):
    _, policy = fitted_tree
    boxes = policy.leaf_boxes()
    assert np.array_equal(boxes.leaves, policy.leaves)
    rng = np.random.default_rng(3)
    X = crowdnav.sample(20_000, random_state=rng)
    leaf_of = policy.apply(X)
    k = np.searchsorted(boxes.leaves, leaf_of)
    assert ((X >= boxes.low[k]) & (X <= boxes.high[k])).all()
    # Every box's float32 corners lie inside it: the box bounds are attained.
    for i in rng.choice(boxes.leaves.size, 40, replace=False):
        lo, hi = boxes.low[i], boxes.high[i]
        for corner in (lo, hi):
            x = np.where(np.isfinite(corner), corner, 0.5).astype(np.float32)
            x = np.clip(x, lo, hi).astype(np.float32)
            assert policy.apply(x)[0] == boxes.leaves[i]
        # One float32 step outside a finite bound leaves the box.
        finite = np.flatnonzero(np.isfinite(hi))
        if finite.size:
            f = finite[0]
            x = np.clip(np.where(np.isfinite(lo), lo, 0.0), lo, hi).astype(np.float32)
            x[f] = np.nextafter(np.float32(hi[f]), np.float32(np.inf))
            assert policy.apply(x)[0] != boxes.leaves[i]


def _domain_boxes_reference(policy):
    """leaf_boxes() intersected with the domain by full-array passes (the former engine code)."""
    b = policy.leaf_boxes()
    dlo, dhi = (x.astype(np.float64) for x in policy.schema.observation_bounds())
    integral = np.asarray(policy.schema.integral, dtype=bool)[None, :]
    lo, hi = np.maximum(b.low, dlo), np.minimum(b.high, dhi)
    np.ceil(lo, out=lo, where=integral)
    np.floor(hi, out=hi, where=integral)
    return lo, hi, (lo > hi).any(1)


def test_leaf_boxes_with_domain_match_full_array_intersection(crowdnav, fitted_tree):
    cell = crowdnav.grid.indices(0).ravel()[0]
    dist = crowdnav.feature_index("goal_dist")
    # A contradictory path: cell <= 0.5, then cell > 0.3 (no integer between: empty).
    contradictory = TreePolicy(
        schema=crowdnav,
        left=[1, 3, -1, 5, -1, -1, -1],
        right=[2, 4, -1, 6, -1, -1, -1],
        feature=[dist, cell, -1, cell, -1, -1, -1],
        threshold=[1.0, 0.5, 0, 0.3, 0, 0, 0],
        action=[-1, -1, 2, -1, 3, 1, 0],
    )
    assert contradictory.leaf_boxes(domain=True).empty.any()
    for policy in (fitted_tree[1], contradictory):
        got = policy.leaf_boxes(domain=True)
        lo, hi, empty = _domain_boxes_reference(policy)
        assert np.array_equal(got.low, lo) and np.array_equal(got.high, hi)
        assert np.array_equal(got.empty, empty)
        assert policy.leaf_boxes().empty is None


def test_structure_statistics(crowdnav):
    policy = small_tree(crowdnav)
    assert (policy.node_count, policy.n_leaves, policy.max_depth) == (3, 2, 1)
    assert policy.depths.tolist() == [0, 1, 1]
    assert policy.parents.tolist() == [-1, 0, 0]
    assert policy.describe_path(2) == ["goal_dist > 1.5"]
    hist = policy.action_histogram()
    assert hist["stop"] == 1 and hist["forward"] == 1 and sum(hist.values()) == 2


def test_save_load_round_trip(tmp_path, fitted_tree):
    _, policy = fitted_tree
    path = tmp_path / "tree.json"
    policy.save(path)
    again = TreePolicy.load(path)
    assert again.content_hash == policy.content_hash
    assert np.array_equal(again.threshold, policy.threshold)  # exact float64 round trip
    doc = json.loads(path.read_text())
    assert doc["format"] == "xain-tree" and doc["format_version"] == 1
    assert doc["schema"]["name"] == "crowdnav" and len(doc["feature_names"]) == 213
    assert doc["provenance"]["method"] == "import"
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_failed_save_keeps_the_old_file(tmp_path, crowdnav, monkeypatch):
    path = tmp_path / "tree.json"
    small_tree(crowdnav).save(path)
    before = path.read_bytes()
    policy = small_tree(crowdnav, action=[-1, 0, 1])

    def broken_dump(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr("xain_verify._io._atomic.os.fsync", broken_dump)
    with pytest.raises(OSError, match="disk full"):
        policy.save(path)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def test_predict_rejects_wrong_shapes_and_nan(crowdnav):
    policy = small_tree(crowdnav)
    with pytest.raises(InputError, match=r"shape \(n, 213\)"):
        policy.predict(np.zeros((2, 5)))
    X = np.zeros((1, 213))
    X[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        policy.predict(X)


def test_sklearn_export_round_trip(crowdnav, fitted_tree):
    _, policy = fitted_tree
    clf = to_sklearn(policy)
    X = crowdnav.sample(20_000, random_state=4)
    assert np.array_equal(clf.predict(X), policy.predict(X))
    back = from_sklearn(clf, schema=crowdnav)
    assert np.array_equal(back.threshold, policy.threshold)
    assert np.array_equal(back.predict(X), policy.predict(X))


def _chain(n_internal):
    """A degenerate chain: node 2k tests goal_dist, node 2k+1 is a leaf."""
    ids = np.arange(n_internal)
    n = 2 * n_internal + 1
    left = np.full(n, -1)
    right = np.full(n, -1)
    left[2 * ids] = 2 * ids + 1
    right[2 * ids] = 2 * ids + 2
    feature = np.where(left >= 0, 0, -1)
    threshold = np.where(left >= 0, 1.0, 0.0)
    action = np.where(left >= 0, -1, 3)
    return dict(left=left, right=right, feature=feature, threshold=threshold, action=action)


def test_deep_chain_statistics_are_fast(crowdnav):
    policy = TreePolicy(schema=crowdnav, **_chain(MAX_DEPTH))
    assert policy.max_depth == MAX_DEPTH
    assert policy.depths[-1] == MAX_DEPTH and policy.depths[1] == 1
    assert policy.parents[-1] == 2 * MAX_DEPTH - 2


def test_a_valid_chain_deeper_than_the_limit_is_refused_quickly(crowdnav):
    # 500k nodes, 250k deep: valid CART, but export and check would grow with depth x nodes.
    start = time.process_time()
    with pytest.raises(InputError, match=rf"249999 deep, more than the limit of {MAX_DEPTH}"):
        TreePolicy(schema=crowdnav, **_chain(249_999))
    assert time.process_time() - start < 5  # CPU seconds: a depth x nodes walk takes minutes
    with pytest.raises(InputError, match="deep, more than the limit"):
        TreePolicy(schema=crowdnav, **_chain(MAX_DEPTH + 1))


def test_tree_arrays_are_copied_and_read_only(crowdnav, fitted_tree):
    clf, policy = fitted_tree
    assert clf.tree_.children_left.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        policy.threshold[0] = 0.0
