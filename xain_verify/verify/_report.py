"""The verification results: what ``check`` found, per tree and spec.

The data classes here are the model; :mod:`._report_json` writes and reads
them as JSON (format ``xain-check-report``, documented in ``specs/README.md``)
and :mod:`._report_formats` renders them as text, JUnit XML and SARIF.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ExitCode

__all__ = [
    "REPORT_FORMAT",
    "REPORT_VERSION",
    "Report",
    "SpecResult",
    "TreeReport",
    "Undecided",
    "Violation",
]

REPORT_FORMAT = "xain-check-report"
#: Version 2: compact witnesses, feature names and grid layout per tree, no paths.
REPORT_VERSION = 2


def _tree_identity(t) -> dict:
    """The fields that identify a checked tree, in JSON reports and certificates alike."""
    return {
        "path": t.path,
        "content_hash": t.content_hash,
        "schema": t.schema,
        "schema_hash": t.schema_hash,
        "nodes": t.nodes,
        "leaves": t.leaves,
    }


def combined_verdict(verdicts) -> str:
    """``violated`` if any part is, else ``undecided``, else ``vacuous``, else ``certified``."""
    verdicts = set(verdicts)
    for v in ("violated", "undecided", "vacuous"):
        if v in verdicts:
            return v
    return "certified"


@dataclass(frozen=True)
class Violation:
    """A violating leaf with a replayed witness state.

    Attributes
    ----------
    leaf : int
        Node id of the leaf.
    action : str
        The leaf's (forbidden) action.
    witness : ndarray of shape (n_features,), float32
        A full state (every feature) that reaches the leaf and satisfies the
        condition; ``tree.predict(witness[None])`` gives ``action``.
    found_by : {"intervals", "intervals+z3", "z3"}
    path : list of str or None
        The conditions from the root to the leaf as stored in a version-1
        report; None otherwise (see :meth:`TreeReport.leaf_path`).
    """

    leaf: int
    action: str
    witness: np.ndarray = field(repr=False, compare=False)
    found_by: str
    path: list | None = None


@dataclass(frozen=True)
class Undecided:
    """A leaf whose query got no answer (timeout, unknown, no float32 witness)."""

    leaf: int
    action: str
    reason: str
    path: list | None = None


@dataclass(frozen=True)
class SpecResult:
    """The outcome of one spec on one tree, with the query counts.

    Every leaf's query is answered by exactly one of: ``unreachable`` (its box
    misses the domain), ``allowed`` (its action is not forbidden),
    ``inherited`` (known UNSAT from an earlier check: its box lies inside a
    leaf proven for this spec with the same action; only repair's re-checks
    have these), ``by_intervals`` and ``z3_queries`` (in solver-only mode
    every other leaf is a z3 query and the first two counts are informational).

    ``non_vacuous`` is True when the condition was shown satisfiable over the
    schema's domain with a non-empty forbidden set (a spec that could be
    violated at all), False when it was shown vacuous, None when that check
    was undecided or not recorded (a version-1 report). ``verdict`` is about
    violations only; :attr:`outcome` is the verdict that counts, where a
    vacuous spec is ``"vacuous"``, never ``"certified"``.
    """

    name: str
    path: str
    file_hash: str
    source: str
    parameters: dict
    leaves: int
    unreachable: int
    allowed: int
    by_intervals: int
    z3_queries: int
    violations: list = field(default_factory=list)
    undecided: list = field(default_factory=list)
    time_s: float = 0.0
    solver_only: bool = False
    stopped_at_first: bool = False
    non_vacuous: bool | None = None
    #: Leaves known UNSAT from an earlier check and not queried again (repair's re-check).
    inherited: int = 0

    @property
    def verdict(self) -> str:
        if self.violations:
            return "violated"
        if self.undecided:
            return "undecided"
        return "certified"

    @property
    def outcome(self) -> str:
        """``verdict``, except that a vacuous spec with no violation is ``"vacuous"``."""
        v = self.verdict
        return "vacuous" if v == "certified" and self.non_vacuous is False else v

    @property
    def violating_leaves(self) -> list[int]:
        return [v.leaf for v in self.violations]


@dataclass(frozen=True)
class TreeReport:
    """All spec results for one tree.

    ``tree`` is the checked :class:`~xain_verify.TreePolicy` (None for a
    report read back from JSON); it is not part of the JSON.
    """

    path: str | None
    content_hash: str
    schema: str
    schema_hash: str
    nodes: int
    leaves: int
    prepare_time_s: float
    results: list
    #: (offset, frames, rows, cols) of the schema's grid, for drawing witnesses; or None.
    grid: tuple | None = None
    feature_names: tuple = ()
    tree: object = field(default=None, repr=False, compare=False)

    @property
    def verdict(self) -> str:
        return combined_verdict(r.outcome for r in self.results)

    @property
    def time_s(self) -> float:
        return self.prepare_time_s + sum(r.time_s for r in self.results)

    def leaf_path(self, v) -> list[str] | None:
        """The conditions from the root to a violation's (or undecided) leaf, in feature names.

        From the tree when the report holds it, else as stored in a version-1
        report, else None (``TreePolicy.describe_path(leaf)`` gives it).
        """
        if self.tree is not None:
            return self.tree.describe_path(v.leaf)
        return v.path

    def nonzero(self, witness) -> dict:
        """The compact view of a witness: the non-grid features and the grid cells that are 1."""
        names = self.feature_names or tuple(f"x[{i}]" for i in range(len(witness)))
        w = np.asarray(witness)
        grid = _grid_mask(len(w), self.grid)
        keep = np.flatnonzero(~grid | (w != 0))
        return {names[i]: _num(v) for i, v in zip(keep.tolist(), w[keep].tolist(), strict=True)}


@dataclass(frozen=True)
class Report:
    """The outcome of ``check``: one :class:`TreeReport` per tree."""

    trees: list
    time_s: float = 0.0

    @property
    def verdict(self) -> str:
        return combined_verdict(t.verdict for t in self.trees)

    @property
    def exit_code(self) -> ExitCode:
        """1 if anything is violated, else 3 if anything is undecided, else 2 if a spec
        is vacuous, else 0."""
        return {
            "violated": ExitCode.VIOLATED,
            "undecided": ExitCode.UNDECIDED,
            "vacuous": ExitCode.BAD_INPUT,
            "certified": ExitCode.OK,
        }[self.verdict]

    def to_dict(self) -> dict:
        """The JSON document (format version :data:`REPORT_VERSION`) as Python objects."""
        from ._report_json import to_json

        return json.loads(to_json(self))

    @classmethod
    def from_dict(cls, doc, *, path=None) -> Report:
        """Read a JSON report document (format version 1 or 2) back into a :class:`Report`.

        Raises
        ------
        InputError
            For anything that is not a report of a known version, naming the
            place (``trees[0].specs[1].violations[3].witness``).
        """
        from ._report_json import _Reader

        return _Reader(path).report(doc)


# ----------------------------------------------------------------------------- witnesses


def _num(v):
    f = float(v)
    return int(f) if f.is_integer() and abs(f) < 2**53 else f


def _grid_mask(n: int, grid) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    if grid is not None:
        offset, frames, rows, cols = grid
        mask[offset : offset + len(frames) * rows * cols] = True
    return mask


def _grid_tuple(schema) -> tuple | None:
    g = schema.grid
    return None if g is None else (g.offset, tuple(g.frames), g.rows, g.cols)


def versions() -> dict:
    import numpy
    import z3

    from .. import __version__

    return {
        "xain_verify": __version__,
        "z3": z3.get_version_string(),
        "numpy": numpy.__version__,
        "python": platform.python_version(),
    }
