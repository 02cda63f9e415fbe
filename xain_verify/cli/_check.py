"""``check``: verify tree policies against spec files."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .._io import atomic_write_text, check_output_path, current_transaction, printable
from .._limits import MAX_HORIZON
from ..exceptions import ExitCode, InputError
from . import float_option, int_option
from ._gate import Specs, add_spec_options, parse_params, project_config, tree_files, tree_schema


def register(sub) -> None:
    p = sub.add_parser(
        "check",
        help="verify trees against spec files (SMT); exit 0 certified, 1 violated, 3 undecided",
        description="Check every leaf of each tree against each spec: is there a state of the "
        "schema's domain that reaches the leaf, satisfies the spec's condition, and gets a "
        "forbidden action? Intervals decide what they decide exactly; z3 decides the rest. "
        "Every violation comes with a witness state that was replayed through the tree. "
        "Specs: every shipped spec for the tree's schema, the project configuration's, and "
        "each --spec; --only-spec replaces them (and the report says so).",
        epilog="Exit codes: 0 every spec certified, 1 a spec is violated, 2 bad input, "
        "3 undecided (a solver timeout or unknown; nothing was certified).",
    )
    p.add_argument(
        "trees",
        nargs="*",
        type=Path,
        metavar="TREE",
        help="tree files (.json); default: the configured [[trees]] globs",
    )
    p.add_argument(
        "--select",
        action="store_true",
        help='check only the given files that are trees ("format": "xain-tree", or a '
        "configured glob), naming the others; no tree among them: say so, exit 0 (the "
        "pre-commit hook)",
    )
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
        "--horizon",
        type=int_option(low=1, high=MAX_HORIZON),
        metavar="K",
        help=f"check K-step specs (specs/horizon/) over K steps of a still world "
        f"(1 <= K <= {MAX_HORIZON}); see `xain-verify check --horizon` in specs/README.md",
    )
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


def _formats() -> dict:
    from ..verify import to_json, to_junit, to_sarif

    return {"json": to_json, "junit": to_junit, "sarif": to_sarif}


def _check(args) -> ExitCode:
    from ..verify import ParameterError, certificate, check, load_trees, to_text

    if args.horizon is not None:
        from ._horizon import check_horizon_command

        return check_horizon_command(args, *parse_params(args.param))
    cfg = project_config(args)
    paths = tree_files(args, cfg)
    if not paths:  # --select, and no tree among the files: say so, never pass quietly
        print(f"xain-verify check: no tree files among the {len(args.trees)} file(s) given; "
              "nothing checked", file=sys.stderr)  # fmt: skip
        return ExitCode.OK
    # A bad tree among several is an error entry of the reports; the others are checked.
    trees, tree_paths, bad_trees = load_trees(paths, schema=lambda p: tree_schema(args, cfg, p))
    if not trees:  # nothing to report on: the first tree's error, as any bad input
        raise InputError(bad_trees[0].message)
    specs = Specs(args, cfg, [t.schema.name for t in trees])
    # Outputs are checked before any work: never an input, a folder that exists.
    inputs = [*paths, *specs.files()]
    if args.schema is not None and Path(args.schema).suffix:
        inputs.append(Path(args.schema))
    outputs = {} if args.select else dict(cfg.reports)
    if args.output is not None:
        outputs[args.format] = args.output
    if args.html is not None:
        outputs["html"] = args.html
    if args.certificate is not None:
        outputs["certificate"] = args.certificate
    for fmt, out in outputs.items():
        others = [*inputs, *(o for f, o in outputs.items() if f != fmt)]
        outputs[fmt] = check_output_path(out, inputs=others, option=_OPTION.get(fmt, "-o"))
    if args.cross_check is not None:
        from ..verify import require_solver

        require_solver(args.cross_check)  # not installed: exit 2 before any work
    if args.emit_smt2 is not None:
        from ..verify import prepare_smt2_folder

        args.emit_smt2 = prepare_smt2_folder(args.emit_smt2)
    try:
        report = check(
            trees,
            specs.selection,
            params=specs.params,
            timeout=args.timeout,
            solver_only=args.solver_only,
            first=args.first,
            paths=tree_paths,
            vacuous="error",  # exit 2 before any work: see specs/README.md
        ).with_errors(bad_trees)
    except ParameterError as exc:
        raise specs.error(exc) from None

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
    cert = outputs.pop("certificate", None)
    if args.output is None:
        sys.stdout.write(summary if args.format == "text" else _formats()[args.format](report))
    elif args.format != "text":
        print(summary, end="", file=sys.stderr)
    _write_reports(report, summary, outputs)
    if crossed is not None and not crossed.agreed and args.format != "text":
        print(crossed.summary(), file=sys.stderr)
    agreed = crossed is None or crossed.agreed
    if cert is not None:
        if report.verdict == "certified" and agreed:
            doc = certificate(report, cross_check=crossed, root=cfg.root)
            atomic_write_text(cert, json.dumps(doc, indent=1) + "\n")
        else:
            why = report.verdict if agreed else "the cross-check failed"
            print(f"xain-verify check: no certificate written ({why})", file=sys.stderr)
    for e in bad_trees:
        print(f"xain-verify check: error: {printable(e.message)}", file=sys.stderr)
    if bad_trees and (transaction := current_transaction()) is not None:
        transaction.commit()  # the reports are complete (an error entry per bad tree): kept, exit 2
    return report.exit_code if agreed else ExitCode.UNDECIDED


#: The option that names each output, for messages.
_OPTION = {"html": "--html", "certificate": "--certificate"}


def _write_reports(report, summary: str, outputs: dict) -> None:
    """Each report format to its file (``-o``, ``--html``, the configured ``[reports]``)."""
    from ..verify import write_json

    for fmt, path in outputs.items():
        if fmt == "json":
            write_json(report, path)  # streamed: a large report is never one string
        elif fmt == "html":
            from ..report import render_report
            from ._report import write_html

            write_html(path, render_report(report), file=sys.stderr)
        else:
            atomic_write_text(path, summary if fmt == "text" else _formats()[fmt](report))
