"""The seam between verification and repair: what a repairer builds on, by name.

:mod:`xain_verify.repair` edits a tree and re-checks it incrementally; it
needs more than :func:`~xain_verify.verify.check` but must not reach into
verify's private modules. Everything it may use is here, and only here:

:func:`check_tree`
    Check one tree against bound specs, with ``proven`` masks for
    incremental re-checks (leaves known UNSAT are not queried again).
:class:`LeafBoxes`
    The exact float32 boxes of (some of) a tree's leaves, intersected with
    the schema's domain: the box each leaf query ranges over.
:class:`Program`, :data:`SAT`, :data:`UNSAT`, :data:`UNKNOWN`
    A condition compiled for vectorised interval reasoning;
    ``Program(condition, schema).decide(LO, HI)`` gives each box's status.
:func:`specs_for`
    The specs (with parameters) ``check`` would check a tree against.
:class:`Spec`, :func:`bind_repair`
    A loaded spec and its bound, type-checked ``[repair]`` rules.
    ``Spec.bind(schema)`` gives the bound spec: its ``condition`` and, kept
    apart, its two parts ``assume`` (the domain constraint, ``lang.TRUE`` if
    none) and ``core``; ``Spec.text`` the source text of each.
:func:`domain_bounds`, :func:`find_state`
    The domain every query ranges over; an exact search (intervals, then z3)
    for a state of a box where a condition holds: a repair's witnesses of a
    conflict or of a state no rule covers.

A change to any of these is a change to repair's contract: keep their
signatures, or change both sides in one commit.
"""

from ._check import specs_for
from ._engine import LeafBoxes, check_tree, domain_bounds, find_state
from ._intervals import SAT, UNKNOWN, UNSAT, Program
from ._spec import Spec, bind_repair

__all__ = [
    "SAT",
    "UNKNOWN",
    "UNSAT",
    "LeafBoxes",
    "Program",
    "Spec",
    "bind_repair",
    "check_tree",
    "domain_bounds",
    "find_state",
    "specs_for",
]
