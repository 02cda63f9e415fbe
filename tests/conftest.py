"""Fixtures shared by every test; helpers (no fixtures) live in ``support.py``."""

import numpy as np
import pytest
from sklearn.tree import DecisionTreeClassifier

from xain_verify import load_schema
from xain_verify.model import from_sklearn


@pytest.fixture(scope="session")
def crowdnav():
    return load_schema("crowdnav")


@pytest.fixture(scope="session")
def fitted_tree(crowdnav):
    """A scikit-learn tree over crowdnav whose thresholds fall between float32 values."""
    rng = np.random.default_rng(7)
    X = crowdnav.sample(6000, random_state=rng)
    # Real-valued features drive most splits, so most thresholds are not 0.5.
    y = np.select(
        [X[:, 1] > 0.3, X[:, 1] < -0.3, X[:, 0] < 1.7, X[:, 3 + 4] > 0.5],
        [0, 4, 3, 5],
        default=2,
    )
    y = np.where(rng.random(y.shape) < 0.1, rng.integers(0, 6, y.shape), y)
    clf = DecisionTreeClassifier(max_leaf_nodes=400, random_state=0).fit(X, y)
    return clf, from_sklearn(clf, schema=crowdnav)
