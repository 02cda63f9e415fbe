"""The verification report for people and CI: text, JUnit XML and SARIF 2.1.0."""

from __future__ import annotations

import json

import numpy as np

from .._io import printable
from ._report import Report, TreeReport

__all__ = ["draw_grid", "to_junit", "to_sarif", "to_text"]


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


def _path_text(t: TreeReport, v) -> str:
    path = t.leaf_path(v)
    if path is None:
        return "(not stored in the JSON report; see xain-verify export TREE)"
    return " and ".join(path) or "(root)"


def to_text(
    report: Report, *, max_cells: int = 40, max_shown: int | None = 20, grids: bool = False
) -> str:
    """A readable report; at most ``max_shown`` violating / undecided leaves per spec
    (None: all), with each witness's grid drawn if ``grids``. The JSON and JUnit
    formats always list every leaf. Every line is terminal-safe: characters from
    files (names, paths, parameters) are escaped by :func:`~xain_verify._io.printable`."""
    lines = []
    for t in report.trees:
        lines.append(
            f"{t.path or '<tree>'}: {t.nodes} nodes, {t.leaves} leaves, schema {t.schema}, "
            f"{t.content_hash[:19]}"
        )
        if t.not_checked:
            lines.append(f"  shipped specs NOT checked: {', '.join(t.not_checked)} (--only-spec)")
        for r in t.results:
            mode = ", solver only" if r.solver_only else ""
            lines.append(
                f"  {r.name} ({_fmt_params(r.parameters)}): {r.outcome.upper()} in "
                f"{r.time_s * 1000:.1f} ms{mode} — {r.leaves} leaves: {r.unreachable} "
                f"unreachable, {r.allowed} allowed action, "
                f"{f'{r.inherited} inherited, ' if r.inherited else ''}"
                f"{r.by_intervals} by intervals, "
                f"{r.z3_queries} z3 queries; {len(r.violations)} violating, "
                f"{len(r.undecided)} undecided"
            )
            if r.outcome == "vacuous":
                lines.append(
                    "    (vacuous: no state of the domain satisfies the condition, or no action "
                    "is forbidden; this certifies nothing)"
                )
            if r.non_vacuous is None and r.verdict == "certified":
                lines.append(
                    "    (not shown that the condition can hold at all: the vacuity check "
                    "was undecided)"
                )
            if r.stopped_at_first:
                lines.append("    (stopped at the first violation: --first)")
            shown_v = r.violations if max_shown is None else r.violations[:max_shown]
            for v in shown_v:
                lines.append(f"    leaf {v.leaf}: {v.action}  [found by {v.found_by}]")
                lines.append(f"      path: {_path_text(t, v)}")
                items = list(t.nonzero(v.witness).items())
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
                lines.append(f"      path: {_path_text(t, u)}")
            if len(shown_u) < len(r.undecided):
                lines.append(f"    ... {len(r.undecided) - len(shown_u)} more undecided leaves")
    for e in report.errors:
        lines.append(f"{e.path}: ERROR, not checked: {e.message}")
    lines.append(
        f"verdict: {report.verdict} (exit {int(report.exit_code)}) in {report.time_s:.3f} s"
    )
    return "\n".join(printable(line) for line in lines) + "\n"


_XML_ESCAPES = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"})


def _xml(text: str) -> str:
    """Text for an XML element or attribute: escaped, control characters written as ``\\xNN``.

    (XML 1.0 has no form for most control characters, even as references.)
    """
    return "\n".join(printable(line) for line in str(text).split("\n")).translate(_XML_ESCAPES)


def to_junit(report: Report) -> str:
    """JUnit XML: a test suite per tree, a test case per spec; a tree that could not be
    checked is a suite with one test case ``load`` holding an ``<error>``."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>']
    n = sum(len(t.results) for t in report.trees) + len(report.errors)
    fails = sum(r.verdict == "violated" for t in report.trees for r in t.results)
    errors = sum(r.outcome in ("undecided", "vacuous") for t in report.trees for r in t.results)
    errors += len(report.errors)
    out.append(
        f'<testsuites name="xain-verify check" tests="{n}" failures="{fails}" '
        f'errors="{errors}" time="{report.time_s:.6f}">'
    )
    for t in report.trees:
        name = _xml(t.path or t.content_hash)
        tf = sum(r.verdict == "violated" for r in t.results)
        te = sum(r.outcome in ("undecided", "vacuous") for r in t.results)
        out.append(
            f'  <testsuite name="{name}" tests="{len(t.results)}" failures="{tf}" '
            f'errors="{te}" time="{t.time_s:.6f}">'
        )
        for r in t.results:
            out.append(
                f'    <testcase classname="{name}" name="{_xml(r.name)}" time="{r.time_s:.6f}">'
            )
            if r.violations:
                body = "\n".join(
                    f"leaf {v.leaf} ({v.action}): {_path_text(t, v)}\n"
                    f"witness: {json.dumps(t.nonzero(v.witness))}"
                    for v in r.violations
                )
                out.append(
                    f'      <failure message="{len(r.violations)} violating leaves" '
                    f'type="violation">{_xml(body)}</failure>'
                )
            elif r.undecided:
                body = "\n".join(f"leaf {u.leaf}: {u.reason}" for u in r.undecided)
                out.append(
                    f'      <error message="{len(r.undecided)} undecided leaves" '
                    f'type="undecided">{_xml(body)}</error>'
                )
            elif r.outcome == "vacuous":
                out.append(
                    '      <error message="vacuous spec: it cannot be violated" type="vacuous">'
                    "no state of the domain satisfies the condition, or no action is forbidden"
                    "</error>"
                )
            out.append("    </testcase>")
        out.append("  </testsuite>")
    for e in report.errors:
        name = _xml(e.path)
        out.append(f'  <testsuite name="{name}" tests="1" failures="0" errors="1" time="0">')
        out.append(f'    <testcase classname="{name}" name="load" time="0">')
        out.append(
            f'      <error message="{_xml(e.message)}" type="bad-input">{_xml(e.message)}</error>'
        )
        out.append("    </testcase>")
        out.append("  </testsuite>")
    out.append("</testsuites>")
    return "\n".join(out) + "\n"


def to_sarif(report: Report) -> str:
    """SARIF 2.1.0: one run, a rule per spec, a result per violating (or undecided) leaf.

    Each result is located on the tree file (``physicalLocation``, line 1: a
    tree file has no line per node) and on the leaf (``logicalLocations``,
    ``nodes[LEAF]``), so code scanning shows it as an annotation on the tree.
    Violations are ``error``; undecided leaves and vacuous specs ``warning``.
    The witness is in the result's ``properties``. A tree that could not be
    checked is a ``toolExecutionNotification`` (level ``error``) on the tree
    file, and the invocation is then not ``executionSuccessful``.
    """
    from urllib.parse import quote

    from .._version import __version__

    rules, index, results = [], {}, []
    for t in report.trees:
        uri = quote((t.path or "tree.json").replace("\\", "/"))
        where = {"artifactLocation": {"uri": uri}, "region": {"startLine": 1}}

        def result(rule: str, level: str, text: str, leaf=None, props=None, where=where, t=t):
            r = {
                "ruleId": rule,
                "ruleIndex": index[rule],
                "level": level,
                "message": {"text": printable(text)},
                "locations": [{"physicalLocation": where}],
            }
            if leaf is not None:
                r["locations"][0]["logicalLocations"] = [
                    {
                        "name": f"leaf {leaf}",
                        "fullyQualifiedName": f"nodes[{leaf}]",
                        "kind": "element",
                    }
                ]
                r["partialFingerprints"] = {"xainLeaf/v1": f"{t.content_hash}:{rule}:{leaf}"}
            if props:
                r["properties"] = props
            results.append(r)

        for r in t.results:
            if r.name not in index:
                index[r.name] = len(rules)
                rules.append(
                    {
                        "id": r.name,
                        "name": r.name,
                        "shortDescription": {"text": printable(f"spec {r.name}")},
                        "fullDescription": {"text": printable(r.source or r.name)},
                        "properties": {"parameters": r.parameters},
                    }
                )
            for v in r.violations:
                result(
                    r.name,
                    "error",
                    f"leaf {v.leaf} takes the forbidden action {v.action} in a state that "
                    f"satisfies spec {r.name} ({_fmt_params(r.parameters)}); witness: "
                    f"{json.dumps(t.nonzero(v.witness))}",
                    v.leaf,
                    {"action": v.action, "found_by": v.found_by, "witness": t.nonzero(v.witness)},
                )
            for u in r.undecided:
                result(
                    r.name, "warning", f"leaf {u.leaf} ({u.action}) undecided: {u.reason}", u.leaf
                )
            if r.outcome == "vacuous":
                result(
                    r.name,
                    "warning",
                    f"spec {r.name} is vacuous ({_fmt_params(r.parameters)}): it cannot be violated",
                )
    log = {
        "$schema": "https://json.schemastore.org/sarif-2.1.0.json",
        "version": "2.1.0",
        "runs": [
            {
                "tool": {
                    "driver": {
                        "name": "xain-verify",
                        "version": __version__,
                        "rules": rules,
                    }
                },
                "invocations": [
                    {
                        "executionSuccessful": not report.errors,
                        "exitCode": int(report.exit_code),
                        "toolExecutionNotifications": [
                            {
                                "level": "error",
                                "message": {"text": printable(e.message)},
                                "locations": [
                                    {
                                        "physicalLocation": {
                                            "artifactLocation": {
                                                "uri": quote(e.path.replace("\\", "/"))
                                            }
                                        }
                                    }
                                ],
                            }
                            for e in report.errors
                        ],
                        "properties": {"verdict": report.verdict},
                    }
                ],
                "results": results,
            }
        ],
    }
    return json.dumps(log, indent=1, allow_nan=False) + "\n"
