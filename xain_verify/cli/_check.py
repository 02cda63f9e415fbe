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
    params = _parse_params(args.param)
    trees = [TreePolicy.load(p) for p in args.trees]

    if args.spec:
        specs = []
        for s in args.spec:
            spec = load_spec(s)
            specs.append(spec)
    else:
        names = sorted({t.schema.name for t in trees})
        specs = [
            s
            for s in (load_spec(n) for n in available_specs())
            if any(n in s.schemas for n in names)
        ]
        if not specs:
            raise InputError(
                f"no shipped spec applies to schema {', '.join(names)}", fix="pass --spec FILE"
            )
    # Overrides: apply by spec name; an override for a spec not being checked is an error.
    by_name = {s.name: s for s in specs}
    for spec_name in params:
        if spec_name not in by_name:
            raise InputError(
                f"--param names spec {spec_name!r}, which is not being checked",
                fix=f"specs being checked: {', '.join(by_name)}",
            )
    specs = [load_spec(s.path, params=params.get(s.name)) if s.name in params else s for s in specs]
    # A spec given explicitly must apply to every tree: bind first, so bad input exits 2 early.
    for tree in trees:
        for s in specs:
            s.bind(tree.schema)

    report = check(
        trees,
        specs,
        timeout=args.timeout,
        solver_only=args.solver_only,
        first=args.first,
        paths=[str(p) for p in args.trees],
    )
    text = {"text": to_text, "json": to_json, "junit": to_junit}[args.format](report)
    if args.output is not None:
        atomic_write_text(args.output, text)
        if args.format != "text":
            print(to_text(report), end="", file=sys.stderr)
    else:
        sys.stdout.write(text)
    if args.certificate is not None:
        if report.verdict == "certified":
            atomic_write_text(args.certificate, json.dumps(certificate(report), indent=1) + "\n")
        else:
            print(f"xain-verify check: no certificate written ({report.verdict})", file=sys.stderr)
    return report.exit_code
