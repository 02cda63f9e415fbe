"""Verification results and their formats: text, JSON, JUnit XML, certificate."""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass, field, fields
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..exceptions import ExitCode

__all__ = [
    "Report",
    "SpecResult",
    "TreeReport",
    "Undecided",
    "Violation",
    "certificate",
    "to_json",
    "to_junit",
    "to_text",
]

CERTIFICATE_FORMAT = "xain-certificate"
REPORT_FORMAT = "xain-check-report"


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
    """``violated`` if any part is, else ``undecided`` if any part is, else ``certified``."""
    verdicts = set(verdicts)
    for v in ("violated", "undecided"):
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
    path : list of str
        The conditions from the root to the leaf, in feature names.
    witness : ndarray of shape (n_features,), float32
        A full state (every feature) that reaches the leaf and satisfies the
        condition; ``tree.predict(witness[None])`` gives ``action``. (A list
        of numbers in the JSON report.)
    nonzero : dict
        The compact view: the non-grid features and the grid cells that are 1.
    found_by : {"intervals", "z3"}
    """

    leaf: int
    action: str
    path: list
    witness: object
    nonzero: dict
    found_by: str


@dataclass(frozen=True)
class Undecided:
    """A leaf whose query got no answer (timeout, unknown, no float32 witness)."""

    leaf: int
    action: str
    path: list
    reason: str


@dataclass(frozen=True)
class SpecResult:
    """The outcome of one spec on one tree, with the query counts.

    Every leaf's query is answered by exactly one of: ``unreachable`` (its box
    misses the domain), ``allowed`` (its action is not forbidden),
    ``by_intervals`` and ``z3_queries`` (in solver-only mode every leaf is a
    z3 query and the first two counts are informational).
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

    @property
    def verdict(self) -> str:
        if self.violations:
            return "violated"
        if self.undecided:
            return "undecided"
        return "certified"

    @property
    def violating_leaves(self) -> list[int]:
        return [v.leaf for v in self.violations]


@dataclass(frozen=True)
class TreeReport:
    """All spec results for one tree."""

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

    @property
    def verdict(self) -> str:
        return combined_verdict(r.verdict for r in self.results)

    @property
    def time_s(self) -> float:
        return self.prepare_time_s + sum(r.time_s for r in self.results)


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
        """1 if anything is violated, else 3 if anything is undecided, else 0."""
        return {
            "violated": ExitCode.VIOLATED,
            "undecided": ExitCode.UNDECIDED,
            "certified": ExitCode.OK,
        }[self.verdict]


# ----------------------------------------------------------------------------- formats


def _spec_dict(r: SpecResult) -> dict:
    d = {f.name: getattr(r, f.name) for f in fields(r) if f.name not in ("violations", "undecided")}
    d["verdict"] = r.verdict
    d["violations"] = [
        {**{f.name: getattr(v, f.name) for f in fields(v)}, "witness": v.witness.tolist()}
        for v in r.violations
    ]
    d["undecided"] = [{f.name: getattr(u, f.name) for f in fields(u)} for u in r.undecided]
    return d


def to_dict(report: Report) -> dict:
    return {
        "format": REPORT_FORMAT,
        "format_version": 1,
        "verdict": report.verdict,
        "exit_code": int(report.exit_code),
        "time_s": report.time_s,
        "versions": versions(),
        "trees": [
            {
                **_tree_identity(t),
                "verdict": t.verdict,
                "prepare_time_s": t.prepare_time_s,
                "specs": [_spec_dict(r) for r in t.results],
            }
            for t in report.trees
        ],
    }


def to_json(report: Report) -> str:
    return json.dumps(to_dict(report), indent=1) + "\n"


def _fmt_params(p: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in p.items()) or "no parameters"


def draw_grid(witness, grid) -> list[str]:
    """The witness's occupancy grid as text, one block per frame, side by side.

    Nearest ring at the bottom, as seen from the robot: the leftmost sector
    (last column) on the left. ``#`` occupied, ``.`` free.
    """
    offset, frames, rows, cols = grid
    w = np.asarray(witness)
    per = rows * cols
    blocks = []
    for f in range(len(frames)):
        cells = w[offset + f * per : offset + (f + 1) * per].reshape(rows, cols)
        blocks.append(["".join("#" if v else "." for v in cells[r, ::-1]) for r in range(rows)])
    out = ["        " + "   ".join(name.center(cols) for name in frames)]
    for r in range(rows - 1, -1, -1):
        out.append(f"    r{r:<2} " + "   ".join(b[r] for b in blocks))
    out.append(
        "        " + "   ".join("^".center(cols) for _ in frames) + "  (robot; left | right)"
    )
    return out


def to_text(
    report: Report, *, max_cells: int = 40, max_shown: int | None = 20, grids: bool = False
) -> str:
    """A readable report; at most ``max_shown`` violating / undecided leaves per spec
    (None: all), with each witness's grid drawn if ``grids``. The JSON and JUnit
    formats always list every leaf."""
    lines = []
    for t in report.trees:
        lines.append(
            f"{t.path or '<tree>'}: {t.nodes} nodes, {t.leaves} leaves, schema {t.schema}, "
            f"{t.content_hash[:19]}"
        )
        for r in t.results:
            mode = ", solver only" if r.solver_only else ""
            lines.append(
                f"  {r.name} ({_fmt_params(r.parameters)}): {r.verdict.upper()} in "
                f"{r.time_s * 1000:.1f} ms{mode} — {r.leaves} leaves: {r.unreachable} unreachable, "
                f"{r.allowed} allowed action, {r.by_intervals} by intervals, "
                f"{r.z3_queries} z3 queries; {len(r.violations)} violating, "
                f"{len(r.undecided)} undecided"
            )
            if r.stopped_at_first:
                lines.append("    (stopped at the first violation: --first)")
            shown_v = r.violations if max_shown is None else r.violations[:max_shown]
            for v in shown_v:
                lines.append(f"    leaf {v.leaf}: {v.action}  [found by {v.found_by}]")
                lines.append(f"      path: {' and '.join(v.path) or '(root)'}")
                items = list(v.nonzero.items())
                shown = ", ".join(f"{k}={val}" for k, val in items[:max_cells])
                more = f", ... ({len(items) - max_cells} more)" if len(items) > max_cells else ""
                lines.append(f"      witness (non-grid features and occupied cells): {shown}{more}")
                if grids and t.grid is not None:
                    lines += ["  " + line for line in draw_grid(v.witness, t.grid)]
            if len(shown_v) < len(r.violations):
                lines.append(
                    f"    ... {len(r.violations) - len(shown_v)} more violating leaves "
                    "(--show all, or --format json for every witness)"
                )
            shown_u = r.undecided if max_shown is None else r.undecided[:max_shown]
            for u in shown_u:
                lines.append(f"    leaf {u.leaf}: {u.action}  UNDECIDED: {u.reason}")
                lines.append(f"      path: {' and '.join(u.path) or '(root)'}")
            if len(shown_u) < len(r.undecided):
                lines.append(f"    ... {len(r.undecided) - len(shown_u)} more undecided leaves")
    lines.append(
        f"verdict: {report.verdict} (exit {int(report.exit_code)}) in {report.time_s:.3f} s"
    )
    return "\n".join(lines) + "\n"


def to_junit(report: Report) -> str:
    """JUnit XML: a test suite per tree, a test case per spec."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>']
    n = sum(len(t.results) for t in report.trees)
    fails = sum(r.verdict == "violated" for t in report.trees for r in t.results)
    errors = sum(r.verdict == "undecided" for t in report.trees for r in t.results)
    out.append(
        f'<testsuites name="xain-verify check" tests="{n}" failures="{fails}" '
        f'errors="{errors}" time="{report.time_s:.6f}">'
    )
    for t in report.trees:
        name = t.path or t.content_hash
        tf = sum(r.verdict == "violated" for r in t.results)
        te = sum(r.verdict == "undecided" for r in t.results)
        out.append(
            f'  <testsuite name={quoteattr(name)} tests="{len(t.results)}" failures="{tf}" '
            f'errors="{te}" time="{t.time_s:.6f}">'
        )
        for r in t.results:
            out.append(
                f"    <testcase classname={quoteattr(name)} name={quoteattr(r.name)} "
                f'time="{r.time_s:.6f}">'
            )
            if r.violations:
                body = "\n".join(
                    f"leaf {v.leaf} ({v.action}): {' and '.join(v.path)}\n"
                    f"witness: {json.dumps(v.nonzero)}"
                    for v in r.violations
                )
                out.append(
                    f"      <failure message={quoteattr(f'{len(r.violations)} violating leaves')} "
                    f'type="violation">{escape(body)}</failure>'
                )
            elif r.undecided:
                body = "\n".join(f"leaf {u.leaf}: {u.reason}" for u in r.undecided)
                out.append(
                    f"      <error message={quoteattr(f'{len(r.undecided)} undecided leaves')} "
                    f'type="undecided">{escape(body)}</error>'
                )
            out.append("    </testcase>")
        out.append("  </testsuite>")
    out.append("</testsuites>")
    return "\n".join(out) + "\n"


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


def certificate(report: Report) -> dict:
    """The certificate document; only for a report whose every spec is certified."""
    if report.verdict != "certified":
        raise ValueError("a certificate needs every spec certified")
    return {
        "format": CERTIFICATE_FORMAT,
        "format_version": 1,
        "statement": "every leaf query (leaf box, schema domain, spec condition, forbidden "
        "action) was answered UNSAT: no state of the domain makes the tree take a "
        "forbidden action in a state satisfying the condition",
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": versions(),
        "time_s": report.time_s,
        "trees": [
            {
                **_tree_identity(t),
                "specs": [
                    {
                        "name": r.name,
                        "path": r.path,
                        "file_hash": r.file_hash,
                        "parameters": r.parameters,
                        "solver_only": r.solver_only,
                        "queries": {
                            "leaves": r.leaves,
                            "unreachable": r.unreachable,
                            "allowed_action": r.allowed,
                            "by_intervals": r.by_intervals,
                            "z3": r.z3_queries,
                            "unsat": r.leaves,
                        },
                        "time_s": r.time_s,
                    }
                    for r in t.results
                ],
            }
            for t in report.trees
        ],
    }
