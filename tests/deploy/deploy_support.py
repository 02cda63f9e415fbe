"""Support of the deploy tests: random trees with awkward thresholds, the shipped trees."""

import json
from pathlib import Path

import numpy as np
import pytest

from xain_verify import TreePolicy
from xain_verify.deploy._compile import find_compiler

REPO = Path(__file__).resolve().parents[2]
TWO_ACTIONS = REPO / "tests/data/deploy_two_actions.toml"

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler ($CC, cc, gcc, clang)")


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
