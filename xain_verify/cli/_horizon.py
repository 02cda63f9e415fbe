"""``check --horizon K``: K-step specs over the tree unrolled in a still world."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .._io import atomic_write_text, check_output_path, resolve_data_file
from ..exceptions import ExitCode, InputError

#: ``check`` options that have no K-step form yet (refused, exit 2, before any work).
_ONE_STEP_ONLY = {
    "certificate": "--certificate",
    "html": "--html",
    "cross_check": "--cross-check",
    "emit_smt2": "--emit-smt2",
    "solver_only": "--solver-only",
    "grid": "--grid",
}


def check_horizon_command(args, params: dict, written: dict) -> ExitCode:
    """``check`` with ``--horizon K`` (``params``/``written``: the parsed ``--param`` items)."""
    from ..model import TreePolicy
    from ..verify import ParameterError, check_horizon, horizon_specs_dir

    for attr, flag in _ONE_STEP_ONLY.items():
        if getattr(args, attr, None):
            raise InputError(
                "not available with --horizon",
                where=flag,
                fix="check K-step specs without it (text or json report)",
            )
    if args.format not in ("text", "json"):
        raise InputError(
            f"--format {args.format} is not available with --horizon",
            where="--format",
            fix="use --format text or json",
        )
    # As for one-step specs: --only-spec is exactly the set, --spec adds to the shipped
    # K-step specs (specs/horizon/), none of them (specs=None) the shipped ones that apply.
    specs = None
    inputs = list(args.trees)
    named = args.only_spec or args.spec
    if named:
        specs = [
            resolve_data_file(s, folder=horizon_specs_dir(), kind="K-step spec") for s in named
        ]
        inputs += specs
        if args.spec:
            specs = [*sorted(horizon_specs_dir().glob("*.toml")), *specs]
    if args.output is not None:
        args.output = check_output_path(args.output, inputs=inputs, option="-o")
    trees = [TreePolicy.load(p, schema=args.schema) for p in args.trees]
    try:
        report = check_horizon(
            trees,
            specs,
            steps=args.horizon,
            params=params,
            timeout=args.timeout,
            max_traces=1 if args.first else 5,
            paths=[str(p) for p in args.trees],
        )
    except ParameterError as exc:
        raise InputError(exc.problem, where=f"--param {written[exc.key]}", fix=exc.fix) from None
    text = report.to_text(max_shown=args.show)
    if args.format == "json":
        doc = json.dumps(report.to_dict()) + "\n"
        if args.output is None:
            sys.stdout.write(doc)
        else:
            atomic_write_text(Path(args.output), doc)
            print(text, end="", file=sys.stderr)
    elif args.output is None:
        sys.stdout.write(text)
    else:
        atomic_write_text(Path(args.output), text)
    return ExitCode(report.exit_code)
