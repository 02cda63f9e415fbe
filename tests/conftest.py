import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sklearn.tree import DecisionTreeClassifier

from xain_verify import TreePolicy, load_schema
from xain_verify.model import from_sklearn

REPO = Path(__file__).resolve().parents[1]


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
