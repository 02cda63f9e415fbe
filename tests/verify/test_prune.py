"""Condition-box pruning (``verify/_prune.py``): exact, and it spares the leaf pass."""

from pathlib import Path

import numpy as np
import pytest
from support import grow_splits

from xain_verify import TreePolicy, load_schema
from xain_verify.verify import _prune, check, domain_bounds, load_spec

REPO = Path(__file__).resolve().parents[2]
TINY = load_schema(REPO / "tests/data/verify_tiny.toml")
ULP = 2.0**-23


def _tree(rng, schema, n_leaves: int) -> TreePolicy:
    def pick(rng, f):
        lo, hi = float(schema.low[f]), float(schema.high[f])
        # Inside the domain, on its ends, one ulp beyond them, and far outside.
        pool = [lo, hi, lo - ULP, hi + ULP, (lo + hi) / 2, lo - 5, hi + 5, lo + ULP / 2]
        return pool[int(rng.integers(len(pool)))]

    left, right, feature, threshold = grow_splits(rng, schema.n_features, n_leaves, pick)
    action = [int(rng.integers(schema.n_actions)) if lf == -1 else -1 for lf in left]
    return TreePolicy(schema=schema, left=left, right=right, feature=feature,
                      threshold=threshold, action=action)  # fmt: skip


@pytest.mark.parametrize("seed", range(20))
def test_domain_walk_equals_the_leaf_boxes(seed):
    rng = np.random.default_rng(seed)
    schema = TINY if seed % 2 else load_schema("crowdnav")
    tree = _tree(rng, schema, int(rng.integers(2, 120)))
    lo, hi = domain_bounds(schema)
    reached = _prune.reached(tree, lo[None], hi[None])
    assert (reached[tree.leaves] == ~tree.leaf_boxes(domain=True).empty).all()


CONDITIONS = [
    "r >= 1.0000002384185791015625 and none(occ[t][:][0])",
    "any(occ[t][0][:]) or mode == 2",
    "count(occ[:][:][:]) >= 3 and r < 1.00000011920928955078125",
    "moving_cells < 1 and mode != 1",
    "r * mode == 2.0000002384185791015625 and occ[t][1][1] == 1",
    "not (occ[t-1][0][0] == 0) and abs(r - 1.0000004) <= 0.0000002",
]


@pytest.mark.parametrize("condition", CONDITIONS)
def test_pruning_changes_no_verdict_and_no_count_total(tmp_path, monkeypatch, condition):
    p = tmp_path / "s.toml"
    p.write_text(
        'name = "s"\ndescription = "d"\nschemas = ["verify-tiny"]\n'
        f"condition = '{condition}'\nforbidden = 'actions - {{forward}}'\n"
    )
    spec = load_spec(p)
    rng = np.random.default_rng(len(condition))
    for _ in range(5):
        tree = _tree(rng, TINY, int(rng.integers(20, 200)))
        pruned = check(tree, [spec]).trees[0].results[0]
        with monkeypatch.context() as m:
            m.setattr(_prune, "condition_boxes", lambda *a: None)
            whole = check(tree, [spec]).trees[0].results[0]
        assert pruned.violating_leaves == whole.violating_leaves
        assert not pruned.undecided and not whole.undecided
        for r in (pruned, whole):
            assert r.leaves == r.unreachable + r.allowed + r.by_intervals + r.z3_queries
        assert (pruned.unreachable, pruned.allowed) == (whole.unreachable, whole.allowed)
        assert pruned.z3_queries <= whole.z3_queries


def test_a_box_condition_boxes_only_the_leaves_it_reaches(monkeypatch):
    tree = TreePolicy.load(REPO / "trees/crowdnav/mviper.json")
    boxed = []
    original = TreePolicy.leaf_boxes

    def spy(self, **kw):
        out = original(self, **kw)
        boxed.append(out.leaves.size)
        return out

    monkeypatch.setattr(TreePolicy, "leaf_boxes", spy)
    r = check(tree, [load_spec("goal-ahead-idle")]).trees[0].results[0]
    assert boxed and max(boxed) < tree.n_leaves / 4  # not every leaf's box
    assert r.by_intervals + r.allowed + r.unreachable + r.z3_queries == tree.n_leaves
    assert len(r.violations) == 28


@pytest.mark.parametrize("seed", range(4))
def test_path_intervals_are_computed_once_per_tree_and_equal_a_fresh_walk(seed):
    rng = np.random.default_rng(27_300 + seed)
    tree = _tree(rng, TINY, int(rng.integers(2, 120)))
    first = _prune.path_intervals(tree)
    assert _prune.path_intervals(tree) is first  # cached on the (immutable) tree
    for cached, fresh in zip(first, _prune._path_intervals(tree), strict=True):
        assert not cached.flags.writeable
        np.testing.assert_array_equal(cached, fresh)
    other = _tree(rng, TINY, 30)  # another tree never reads this one's intervals
    for got, fresh in zip(_prune.path_intervals(other), _prune._path_intervals(other), strict=True):
        np.testing.assert_array_equal(got, fresh)
