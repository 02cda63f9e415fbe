"""``verify-certificate``: recompute everything a certificate claims, trust none of it."""

from __future__ import annotations

import sys
from pathlib import Path

from ..exceptions import ExitCode
from . import add_root_option, float_option
from ._check import add_cross_check_option
from ._gate import add_config_options, project_config


def register(sub) -> None:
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
        "--require",
        action="append",
        metavar="NAME|FILE",
        help="a spec the certificate must cover (repeatable), besides the shipped ones for "
        "the schema and the configured ones",
    )
    v.add_argument(
        "--require-shipped",
        action="store_true",
        help="fail a certificate that says it left a shipped spec out (check --only-spec)",
    )
    v.add_argument(
        "--env-config",
        type=Path,
        metavar="FILE",
        help="a TOML file of the deployment's env configuration (goal_tolerance = 0.1): "
        "every domain parameter the certificate assumed must cover it",
    )
    add_config_options(v)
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


def _verify_certificate(args) -> ExitCode:
    from .._io import printable
    from ..verify import to_text, verify_certificate

    cfg = project_config(args)
    result = verify_certificate(
        args.cert,
        args.tree,
        specs_dir=args.specs,
        root=cfg.root,
        required=[*cfg.specs, *(args.require or [])],
        require_shipped=args.require_shipped,
        env_config=_env_config(args.env_config),
        strict=args.strict,
        timeout=args.timeout,
        schema=args.schema,
        cross_check=args.cross_check,
        allowed_roots=args.root,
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
        if result.not_checked:
            what += f"; shipped specs NOT checked: {', '.join(result.not_checked)}"
    elif result.changes:
        what = f"NOT verified: {len(result.changes)} change(s) since certification"
    elif result.cross_check is not None and not result.cross_check.agreed:
        what = f"NOT verified: the {result.cross_check.solver} cross-check failed"
    else:
        what = f"NOT verified: the check is now {result.report.verdict}"
    print(printable(f"certificate {args.cert}: {what} (exit {int(result.exit_code)})"))
    return result.exit_code


def _env_config(path) -> dict | None:
    """``--env-config FILE``: a TOML table of the deployment's env keyword arguments."""
    if path is None:
        return None
    from .._io import read_toml

    data, _ = read_toml(path, kind="env configuration")
    return data
