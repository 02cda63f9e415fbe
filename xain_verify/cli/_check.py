"""``check``: verify tree policies against spec files."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .._io import atomic_write_text, check_output_path, current_transaction, printable
from ..exceptions import ExitCode, InputError
from . import add_root_option, float_option, int_option


def add_spec_options(p) -> None:
    """``--spec``, ``--param`` and ``-s/--schema``: how ``check`` and ``fix`` choose specs."""
    p.add_argument(
        "--spec",
        action="append",
        default=None,
        metavar="NAME|FILE",
        help="a shipped spec name or a spec file (repeatable; default: all shipped specs "
        "for the schema)",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="SPEC.NAME=VALUE",
        help="override a spec parameter, e.g. freezing.m_A=2 or collision.C_F=[3,4,5]",
    )
    p.add_argument(
        "-s",
        "--schema",
        metavar="NAME|FILE",
        help="schema for trees made over a schema file that is not shipped",
    )


def register(sub) -> None:
    p = sub.add_parser(
        "check",
        help="verify trees against spec files (SMT); exit 0 certified, 1 violated, 3 undecided",
        description="Check every leaf of each tree against each spec: is there a state of the "
        "schema's domain that reaches the leaf, satisfies the spec's condition, and gets a "
        "forbidden action? Intervals decide what they decide exactly; z3 decides the rest. "
        "Every violation comes with a witness state that was replayed through the tree. "
        "Default specs: every shipped spec for the tree's schema.",
        epilog="Exit codes: 0 every spec certified, 1 a spec is violated, 2 bad input, "
        "3 undecided (a solver timeout or unknown; nothing was certified).",
    )
    p.add_argument("trees", nargs="+", type=Path, metavar="TREE", help="tree files (.json)")
    add_spec_options(p)
    p.add_argument("--format", choices=["text", "json", "junit", "sarif"], default="text")
    p.add_argument("-o", "--output", help="write the report here (default: stdout)")
    p.add_argument(
        "--certificate",
        metavar="FILE",
        help="write a JSON certificate, only when every spec is certified",
    )
    p.add_argument(
        "--timeout",
        type=float_option(low=0, low_open=True),
        default=10.0,
        metavar="S",
        help="z3 timeout per leaf query in seconds (default 10); a timeout exits 3",
    )
    p.add_argument("--first", action="store_true", help="stop each spec at its first violation")
    p.add_argument(
        "--grid",
        action="store_true",
        help="text format: draw each witness's occupancy grid (t, t-1, t-2 side by side)",
    )
    p.add_argument(
        "--show",
        type=_shown,
        default=20,
        metavar="N|all",
        help="text format: violating leaves listed per spec (default 20; json/junit list all)",
    )
    p.add_argument(
        "--html", metavar="FILE", help="also write the HTML report (as `xain-verify report`)"
    )
    p.add_argument(
        "--solver-only",
        action="store_true",
        help="send every leaf query to z3 (no interval reasoning); for cross-checking",
    )
    add_cross_check_option(p)
    p.add_argument(
        "--emit-smt2",
        type=Path,
        metavar="DIR",
        help="write a standalone SMT-LIB2 file per (tree, spec, leaf) not trivially decided "
        "into DIR (new or empty), for any SMT solver to re-decide",
    )
    p.set_defaults(func=_check)

    v = sub.add_parser(
        "verify-certificate",
        help="re-verify a certificate: same tree, spec files and parameters, still certified",
        description="Recompute what a certificate written by `check --certificate` claims: the "
        "tree's content hash, every spec file's hash and the effective parameters, then run "
        "the check again. Different xain-verify or z3 versions are a warning (--strict: a "
        "failure).",
        epilog="Exit codes: 0 everything matches and still holds, 1 something changed (named) "
        "or the check no longer certifies, 2 bad input (a truncated certificate, an unknown "
        "format version, a tree that is not the certified one), 3 the re-check is undecided.",
    )
    v.add_argument("cert", type=Path, metavar="CERT", help="the certificate (.json)")
    v.add_argument(
        "tree",
        type=Path,
        nargs="?",
        metavar="TREE",
        help="the certified tree (default: the path the certificate records)",
    )
    v.add_argument(
        "--specs", type=Path, metavar="DIR", help="folder of the spec files (by file name)"
    )
    v.add_argument(
        "-s", "--schema", metavar="NAME|FILE", help="schema for trees over an unshipped schema"
    )
    v.add_argument(
        "--strict", action="store_true", help="a different xain-verify or z3 version fails"
    )
    v.add_argument(
        "--timeout",
        type=float_option(low=0, low_open=True),
        default=10.0,
        metavar="S",
        help="z3 timeout per leaf query in seconds (default 10)",
    )
    add_cross_check_option(v)
    add_root_option(v, "certificate")
    v.set_defaults(func=_verify_certificate)


def add_cross_check_option(p) -> None:
    p.add_argument(
        "--cross-check",
        choices=("cvc5",),  # verify._crosscheck.SOLVERS (not imported at start-up)
        metavar="SOLVER",
        help="re-decide every leaf with a second solver (cvc5, from `xain-verify[cvc5]`); "
        "a disagreement or an undecided query exits 3 and certifies nothing",
    )


def _shown(text: str) -> int | None:
    return None if text == "all" else int_option(low=0)(text)


def _parse_params(items: list[str]) -> tuple[dict[str, str], dict[str, str]]:
    """``--param`` items as ``{"SPEC.NAME": "VALUE"}``, and each key's item as written."""
    params, written = {}, {}
    for item in items:
        key, eq, value = item.partition("=")
        spec, dot, name = key.strip().partition(".")
        if not eq or not dot or not spec or not name or not value.strip():
            raise InputError(
                "expected SPEC.NAME=VALUE",
                where=f"--param {item}",
                fix="e.g. --param freezing.m_A=2",
            )
        key = f"{spec.strip()}.{name.strip()}"
        params[key], written[key] = value.strip(), item
    return params, written


def _spec_files(args) -> list[Path]:
    """The spec files this run reads: outputs must not overwrite them."""
    from .._io import resolve_data_file
    from ..verify import specs_dir

    if not args.spec:
        return sorted(specs_dir().glob("*.toml"))
    return [resolve_data_file(s, folder=specs_dir(), kind="spec") for s in args.spec]


def _formats() -> dict:
    from ..verify import to_json, to_junit, to_sarif

    return {"json": to_json, "junit": to_junit, "sarif": to_sarif}


def _check(args) -> ExitCode:
    from ..verify import ParameterError, certificate, check, load_trees, to_text, write_json

    params, written = _parse_params(args.param)
    # Outputs are checked before any work: never an input, a folder that exists.
    inputs = [*args.trees, *_spec_files(args)]
    if args.schema is not None and Path(args.schema).suffix:
        inputs.append(Path(args.schema))
    if args.output is not None:
        args.output = check_output_path(args.output, inputs=inputs, option="-o")
    if args.certificate is not None:
        others = inputs if args.output is None else [*inputs, args.output]
        args.certificate = check_output_path(
            args.certificate, inputs=others, option="--certificate"
        )
    if args.html is not None:
        args.html = check_output_path(args.html, inputs=inputs, option="--html")
    if args.cross_check is not None:
        from ..verify import require_solver

        require_solver(args.cross_check)  # not installed: exit 2 before any work
    if args.emit_smt2 is not None:
        from ..verify import prepare_smt2_folder

        args.emit_smt2 = prepare_smt2_folder(args.emit_smt2)
    trees, tree_paths, bad_trees = load_trees(args.trees, schema=args.schema)
    if not trees:  # nothing to report on: the first tree's error, as any bad input
        raise InputError(bad_trees[0].message)
    try:
        report = check(
            trees,
            args.spec,
            params=params,
            timeout=args.timeout,
            solver_only=args.solver_only,
            first=args.first,
            paths=tree_paths,
            vacuous="error",  # exit 2 before any work: see specs/README.md
        ).with_errors(bad_trees)
    except ParameterError as exc:
        raise InputError(exc.problem, where=f"--param {written[exc.key]}", fix=exc.fix) from None

    crossed = None
    if args.cross_check is not None:
        from ..verify import cross_check

        crossed = cross_check(report, solver=args.cross_check, timeout=args.timeout)
    if args.emit_smt2 is not None:
        from ..verify import write_smt2

        files = write_smt2(report, args.emit_smt2)
        print(
            f"xain-verify check: {len(files)} SMT-LIB2 file(s) in {args.emit_smt2}", file=sys.stderr
        )
    summary = to_text(report, max_shown=args.show, grids=args.grid)
    if crossed is not None:
        summary += crossed.summary() + "\n"
    if args.output is None:
        sys.stdout.write(summary if args.format == "text" else _formats()[args.format](report))
    else:
        if args.format == "json":
            write_json(report, args.output)  # streamed: a large report is never one string
        else:
            text = summary if args.format == "text" else _formats()[args.format](report)
            atomic_write_text(args.output, text)
        if args.format != "text":
            print(summary, end="", file=sys.stderr)
    if args.html is not None:
        from ..report import render_report
        from ._report import write_html

        write_html(args.html, render_report(report), file=sys.stderr)
    if crossed is not None and not crossed.agreed and args.format != "text":
        print(crossed.summary(), file=sys.stderr)
    agreed = crossed is None or crossed.agreed
    if args.certificate is not None:
        if report.verdict == "certified" and agreed:
            doc = certificate(report, cross_check=crossed)
            atomic_write_text(args.certificate, json.dumps(doc, indent=1) + "\n")
        else:
            why = report.verdict if agreed else "the cross-check failed"
            print(f"xain-verify check: no certificate written ({why})", file=sys.stderr)
    for e in bad_trees:
        print(f"xain-verify check: error: {printable(e.message)}", file=sys.stderr)
    if bad_trees and (outputs := current_transaction()) is not None:
        outputs.commit()  # the reports are complete (an error entry per bad tree): kept, exit 2
    return report.exit_code if agreed else ExitCode.UNDECIDED


def _verify_certificate(args) -> ExitCode:
    from .._io import printable
    from ..verify import to_text, verify_certificate

    result = verify_certificate(
        args.cert,
        args.tree,
        specs_dir=args.specs,
        strict=args.strict,
        timeout=args.timeout,
        schema=args.schema,
        cross_check=args.cross_check,
        root=args.root,
    )
    for w in result.warnings:
        print(printable(f"xain-verify verify-certificate: warning: {w}"), file=sys.stderr)
    for c in result.changes:
        print(printable(f"changed: {c}"))
    if result.report is not None:
        sys.stdout.write(to_text(result.report, max_shown=5))
    if result.cross_check is not None:
        print(result.cross_check.summary())
    if result.verified:
        what = "verified: the tree, spec files and parameters match and every spec still holds"
    elif result.changes:
        what = f"NOT verified: {len(result.changes)} change(s) since certification"
    elif result.cross_check is not None and not result.cross_check.agreed:
        what = f"NOT verified: the {result.cross_check.solver} cross-check failed"
    else:
        what = f"NOT verified: the check is now {result.report.verdict}"
    print(printable(f"certificate {args.cert}: {what} (exit {int(result.exit_code)})"))
    return result.exit_code
