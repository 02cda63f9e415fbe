"""Repair tree policies against their specs without retraining, and prove the repair.

>>> from xain_verify import TreePolicy
>>> from xain_verify.repair import fix
>>> from xain_verify.verify import check
>>> tree = TreePolicy.load("trees/examples/handbuilt.json")  # leaf 18 freezes
>>> result = fix(tree, ["freezing"])
>>> int(result.exit_code), result.summary_line
(0, '1 of 19 nodes modified; 1 leaves split (+18 nodes); 0 leaves relabelled; 37 nodes after repair')
>>> check([result.tree], ["freezing"]).verdict
'certified'

Each spec's ``[repair]`` table (specs/README.md, "Repair") says what to do
where the spec is violated; :func:`fix` rewrites only the flagged leaves,
re-verifies every spec, iterates to a fixed point and records every change in
the output tree's provenance. See :mod:`xain_verify.repair._fix`.
:func:`fix_oscillation` is the paper's oscillation fix (Algorithms 3 and 4),
re-verified the same way; see :mod:`xain_verify.repair._oscillation`.
"""

from ._fix import MAX_ATOM_CELLS, MAX_ROUNDS, MAX_SPLITS, Conflict, FixResult, fix, split_points
from ._oscillation import (
    OscillationFixResult,
    OscillationPlan,
    alleviate_oscillation,
    best_split,
    fix_oscillation,
    slow_variant,
)

__all__ = [
    "MAX_ATOM_CELLS",
    "MAX_ROUNDS",
    "MAX_SPLITS",
    "Conflict",
    "FixResult",
    "OscillationFixResult",
    "OscillationPlan",
    "alleviate_oscillation",
    "best_split",
    "fix",
    "fix_oscillation",
    "slow_variant",
    "split_points",
]
