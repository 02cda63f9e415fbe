"""Repair tree policies against their specs without retraining, and prove the repair.

>>> from xain_verify import TreePolicy
>>> from xain_verify.repair import fix
>>> from xain_verify.verify import check
>>> tree = TreePolicy.load("trees/examples/handbuilt.json")  # leaf 18 freezes
>>> result = fix(tree, ["freezing"])
>>> int(result.exit_code), result.summary_line
(0, '1 of 19 nodes modified; 1 leaves split, 0 sharing a patch (+6 nodes, 6.00 per rewritten leaf); 0 leaves relabelled; 25 nodes after repair')
>>> check([result.tree], ["freezing"]).verdict
'certified'

Each spec's ``[repair]`` table (specs/README.md, "Repair") says what to do
where the spec is violated; :func:`fix` rewrites only the flagged leaves,
choosing each part's action over every spec at once (the output depends on
the set of specs, not their order), re-verifies every spec, iterates to a
fixed point and records every change in the output tree's provenance. See
:mod:`xain_verify.repair._fix`, :mod:`._realize` (the choice and its
tie-break) and :mod:`._build` (small trees). :func:`compare` runs the tree
before and after on the same seeds; :func:`fix_document` is the outcome as
``fix --format json`` prints it. :func:`fix_oscillation` is the paper's
oscillation fix (Algorithms 3 and 4), re-verified the same way; see
:mod:`xain_verify.repair._oscillation`.
"""

from ._compare import compare
from ._document import changes_by_spec, fix_document, fix_text, patch_actions
from ._fix import MAX_ROUNDS, Conflict, FixResult, fix
from ._oscillation import (
    OscillationFixResult,
    OscillationPlan,
    alleviate_oscillation,
    best_split,
    fix_oscillation,
    observation_worlds,
    slow_variant,
)
from ._points import MAX_ATOM_CELLS, split_points
from ._realize import MAX_SPLITS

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
    "changes_by_spec",
    "compare",
    "fix",
    "fix_document",
    "fix_oscillation",
    "fix_text",
    "observation_worlds",
    "patch_actions",
    "slow_variant",
    "split_points",
]
