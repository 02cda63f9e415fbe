"""Verification of tree policies against spec files (SMT with interval pre-decision).

>>> from xain_verify import TreePolicy
>>> from xain_verify.verify import check, load_spec
>>> tree = TreePolicy.load("trees/examples/handbuilt.json")      # doctest: +SKIP
>>> report = check([tree], [load_spec("freezing")])              # doctest: +SKIP
>>> report.verdict, report.trees[0].results[0].violating_leaves  # doctest: +SKIP
('violated', [18])
"""

from __future__ import annotations

import time

from ._engine import InternalCheckError, check_tree, domain_bounds
from ._report import (
    Report,
    SpecResult,
    TreeReport,
    Undecided,
    Violation,
    certificate,
    to_json,
    to_junit,
    to_text,
)
from ._spec import BoundSpec, Spec, available_specs, load_spec, specs_dir
from .lang import ParseError

__all__ = [
    "BoundSpec",
    "InternalCheckError",
    "ParseError",
    "Report",
    "Spec",
    "SpecResult",
    "TreeReport",
    "Undecided",
    "Violation",
    "available_specs",
    "certificate",
    "check",
    "default_specs",
    "domain_bounds",
    "load_spec",
    "specs_dir",
    "to_json",
    "to_junit",
    "to_text",
]


def default_specs(schema_name: str) -> list[Spec]:
    """Every shipped spec that applies to the schema ``schema_name``."""
    specs = [load_spec(name) for name in available_specs()]
    return [s for s in specs if schema_name in s.schemas]


def check(
    trees,
    specs=None,
    *,
    timeout: float | None = 10.0,
    solver_only: bool = False,
    first: bool = False,
    paths=None,
) -> Report:
    """Check tree policies against specs.

    Parameters
    ----------
    trees : TreePolicy or list of TreePolicy
    specs : Spec, str or list of them, optional
        Specs (or shipped names / paths); default: every shipped spec that
        applies to each tree's schema.
    timeout : float or None, default=10.0
        Per-query z3 timeout in seconds; a timeout makes the spec undecided
        (never certified). None waits as long as z3 takes.
    solver_only : bool, default=False
        Send every leaf's query to z3, with no interval reasoning.
    first : bool, default=False
        Stop each spec at its first violating leaf.
    paths : list of str, optional
        The trees' file names, for the report.

    Returns
    -------
    Report
        ``report.exit_code`` is 0 (all certified), 1 (a violation) or 3 (undecided).

    Raises
    ------
    InputError
        A spec that does not parse, bind, or apply to a tree's schema.
    InternalCheckError
        A witness that does not replay (a bug; never reported as a pass).
    """
    from ..model import TreePolicy

    if isinstance(trees, TreePolicy):
        trees = [trees]
    trees = list(trees)
    bad = [type(t).__name__ for t in trees if not isinstance(t, TreePolicy)]
    if bad:
        raise TypeError(f"trees must be TreePolicy objects, got {bad[0]}")
    if isinstance(specs, (str, Spec, BoundSpec)):
        specs = [specs]
    if paths is not None and len(paths) != len(trees):
        raise ValueError(f"{len(paths)} paths for {len(trees)} trees")
    if timeout is not None and not timeout > 0:
        raise ValueError("timeout must be a positive number of seconds")
    t0 = time.perf_counter()
    out = []
    for i, tree in enumerate(trees):
        chosen = default_specs(tree.schema.name) if specs is None else list(specs)
        path = None if paths is None else str(paths[i])
        out.append(
            check_tree(
                tree, chosen, timeout=timeout, solver_only=solver_only, first=first, tree_path=path
            )
        )
    return Report(trees=out, time_s=time.perf_counter() - t0)
