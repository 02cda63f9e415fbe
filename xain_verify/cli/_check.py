"""``check``: verify tree policies against spec files."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .._io import atomic_write_text
from ..exceptions import ExitCode, InputError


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
    p.add_argument("--format", choices=["text", "json", "junit"], default="text")
    p.add_argument("-o", "--output", type=Path, help="write the report here (default: stdout)")
    p.add_argument(
        "--certificate",
        type=Path,
        metavar="FILE",
        help="write a JSON certificate, only when every spec is certified",
    )
    p.add_argument(
        "--timeout",
        type=float,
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
        default="20",
        metavar="N|all",
        help="text format: violating leaves listed per spec (default 20; json/junit list all)",
    )
    p.add_argument(
        "--solver-only",
        action="store_true",
        help="send every leaf query to z3 (no interval reasoning); for cross-checking",
    )
    p.set_defaults(func=_check)


def _parse_params(items: list[str]) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, eq, value = item.partition("=")
        spec, dot, name = key.partition(".")
        if not eq or not dot or not spec or not name or not value:
            raise InputError(
                f"bad --param {item!r}", fix="write --param SPEC.NAME=VALUE, e.g. freezing.m_A=2"
            )
        out.setdefault(spec.strip(), {})[name.strip()] = value.strip()
    return out


def _check(args) -> ExitCode:
    from ..model import TreePolicy
    from ..verify import (
        Report,
        available_specs,
        certificate,
        check,
        load_spec,
        to_json,
        to_junit,
        to_text,
    )

    if not args.timeout > 0:
        raise InputError(f"--timeout must be positive, got {args.timeout}")
    if args.show == "all":
        max_shown = None
    elif args.show.isdigit():
        max_shown = int(args.show)
    else:
        raise InputError(f"--show takes a number or 'all', got {args.show!r}")
    params = _parse_params(args.param)
    trees = [TreePolicy.load(p, schema=args.schema) for p in args.trees]

    if args.spec:
        chosen = {None: [load_spec(s) for s in args.spec]}
    else:
        # Default: every shipped spec that applies to each tree's schema.
        shipped = [load_spec(n) for n in available_specs()]
        chosen = {}
        for t in trees:
            specs = [s for s in shipped if t.schema.name in s.schemas]
            if not specs:
                raise InputError(
                    f"no shipped spec applies to schema {t.schema.name!r}", fix="pass --spec FILE"
                )
            chosen[t.schema.name] = specs
    names = {s.name for specs in chosen.values() for s in specs}
    for spec_name in params:
        if spec_name not in names:
            raise InputError(
                f"--param names spec {spec_name!r}, which is not being checked",
                fix=f"specs being checked: {', '.join(sorted(names))}",
            )
    chosen = {
        key: [load_spec(s.path, params=params[s.name]) if s.name in params else s for s in specs]
        for key, specs in chosen.items()
    }
    # Bind first, so that a spec for another schema or a bad name exits 2 before any work.
    for tree in trees:
        for s in chosen[None if args.spec else tree.schema.name]:
            s.bind(tree.schema)

    reports = []
    for path, tree in zip(args.trees, trees, strict=True):
        reports.append(
            check(
                [tree],
                chosen[None if args.spec else tree.schema.name],
                timeout=args.timeout,
                solver_only=args.solver_only,
                first=args.first,
                paths=[str(path)],
            )
        )
    report = Report(
        trees=[t for r in reports for t in r.trees], time_s=sum(r.time_s for r in reports)
    )
    if args.format == "text":
        text = to_text(report, max_shown=max_shown, grids=args.grid)
    else:
        text = {"json": to_json, "junit": to_junit}[args.format](report)
    if args.output is not None:
        atomic_write_text(args.output, text)
        if args.format != "text":
            print(to_text(report, max_shown=max_shown, grids=args.grid), end="", file=sys.stderr)
    else:
        sys.stdout.write(text)
    if args.certificate is not None:
        if report.verdict == "certified":
            atomic_write_text(args.certificate, json.dumps(certificate(report), indent=1) + "\n")
        else:
            print(f"xain-verify check: no certificate written ({report.verdict})", file=sys.stderr)
    return report.exit_code
