"""Build the hand-built example trees over the ``crowdnav`` schema.

``handbuilt.json`` has one known freezing leaf: a stationary obstacle straight
ahead in the nearest ring (occupied at t and at t-1) makes it ``stop``.
``handbuilt_repaired.json`` is its twin after the XAI-N freezing fix
(Algorithm 2): that leaf rotates left instead. Every other leaf is the same.

Deterministic: run ``python trees/examples/build_handbuilt.py`` from anywhere;
it rewrites both files next to this script.
"""

from __future__ import annotations

from pathlib import Path

from xain_verify import TreePolicy, load_schema

HERE = Path(__file__).resolve().parent


def _flatten(spec, schema):
    """Nested ``(feature, threshold, left, right)`` / action-name tuples -> node arrays (preorder)."""
    left, right, feature, threshold, action = [], [], [], [], []

    def visit(node) -> int:
        i = len(left)
        left.append(-1)
        right.append(-1)
        if isinstance(node, str):
            feature.append(-1)
            threshold.append(0.0)
            action.append(schema.action_index(node))
            return i
        name, t, lo, hi = node
        feature.append(schema.feature_index(name))
        threshold.append(float(t))
        action.append(-1)
        left[i] = visit(lo)
        right[i] = visit(hi)
        return i

    visit(spec)
    return {
        "left": left,
        "right": right,
        "feature": feature,
        "threshold": threshold,
        "action": action,
    }


def build(*, repaired: bool) -> TreePolicy:
    schema = load_schema("crowdnav")
    # The front columns C_F = 4, 5 (-24..+24 deg); rows 0, 1, 2 reach 0.7 m.
    clear_ahead = (
        "goal_bearing",
        -0.3,
        "forward-right",
        ("goal_bearing", 0.3, "forward", "forward-left"),
    )
    row2 = (
        "occ[t][r2][c4]",
        0.5,
        ("occ[t][r2][c5]", 0.5, clear_ahead, "slow-forward-left"),
        "slow-forward-right",
    )
    rows1 = (
        "occ[t][r1][c4]",
        0.5,
        ("occ[t][r1][c5]", 0.5, row2, "rotate-left"),
        "rotate-left",
    )
    # Obstacle in the nearest ring, straight ahead (right half of the front).
    blocked = (
        "occ[t-1][r0][c4]",
        0.5,
        "rotate-right",  # it just arrived: it is moving, turn away
        "rotate-left" if repaired else "stop",  # it was already there: the freezing leaf
    )
    root = ("occ[t][r0][c4]", 0.5, ("occ[t][r0][c5]", 0.5, rows1, "rotate-left"), blocked)
    provenance = {
        "method": "hand-built",
        "script": "trees/examples/build_handbuilt.py",
        "parameters": {"repaired": repaired},
        "note": "freezing fix (XAI-N Algorithm 2) applied to the stop leaf"
        if repaired
        else "one known freezing leaf: stop in front of a stationary obstacle",
    }
    return TreePolicy(schema=schema, provenance=provenance, **_flatten(root, schema))


def main() -> None:
    for repaired, name in ((False, "handbuilt.json"), (True, "handbuilt_repaired.json")):
        tree = build(repaired=repaired)
        tree.save(HERE / name)
        print(f"wrote {HERE / name}: {tree.node_count} nodes, {tree.n_leaves} leaves")


if __name__ == "__main__":
    main()
