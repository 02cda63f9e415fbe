"""``fix`` is a function of the set of specs: every order of ``--spec`` gives the same bytes."""

import itertools

import numpy as np
import pytest
from sklearn.tree import DecisionTreeClassifier

from xain_verify.model import from_sklearn, load_schema
from xain_verify.repair import fix
from xain_verify.verify import check, default_specs

SCHEMA = load_schema("crowdnav")


def random_tree(seed: int, leaves: int = 40):
    """A CART tree on random states (half of them still) with random actions: many
    violations of every shipped spec, in leaves that overlap several specs."""
    rng = np.random.default_rng(seed)
    X = SCHEMA.sample(4000, random_state=seed)
    g = SCHEMA.grid
    still = rng.random(X.shape[0]) < 0.5
    for frame in (1, 2):
        X[np.ix_(still, g.indices(frame).ravel())] = X[np.ix_(still, g.indices(0).ravel())]
    y = rng.integers(0, SCHEMA.n_actions, X.shape[0])
    clf = DecisionTreeClassifier(max_leaf_nodes=leaves, random_state=seed).fit(X, y)
    return from_sklearn(clf, schema=SCHEMA, provenance={"method": "test", "seed": seed})


def _bytes(result) -> str:
    return result.tree.to_json() if hasattr(result.tree, "to_json") else result.tree.content_hash


@pytest.mark.parametrize("seed", [0, 1])
def test_all_24_orders_of_the_shipped_specs_give_identical_bytes(seed, tmp_path):
    tree = random_tree(seed)
    specs = default_specs("crowdnav")
    assert len(specs) == 4
    report = check(tree, specs).trees[0]
    assert sum(bool(r.violations) for r in report.results) >= 2  # a real multi-spec repair
    outputs = set()
    codes = set()
    for k, order in enumerate(itertools.permutations(specs)):
        result = fix(tree, list(order))
        codes.add(int(result.exit_code))
        path = tmp_path / f"out{k}.json"
        result.tree.save(path)
        outputs.add(path.read_bytes())
    assert len(codes) == 1 and len(outputs) == 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2, 8))
def test_all_24_orders_give_identical_bytes_more_trees(seed, tmp_path):
    test_all_24_orders_of_the_shipped_specs_give_identical_bytes(seed, tmp_path)
