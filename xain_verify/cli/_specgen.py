"""``spec footprint``: spec files derived from the robot's geometry."""

from __future__ import annotations

from pathlib import Path

from .._io import atomic_write_text, check_output_dir, check_output_path
from ..exceptions import ExitCode, InputError
from . import float_option


def register(sub) -> None:
    p = sub.add_parser(
        "spec",
        help="generate spec files (footprint: the cells each action sweeps)",
        description="Generate spec files from a schema.",
    )
    kinds = p.add_subparsers(dest="kind", metavar="KIND", parser_class=type(p))
    kinds.required = True
    f = kinds.add_parser(
        "footprint",
        help="one spec per swept-cell set: forbid an action where a cell its footprint "
        "sweeps within the horizon is occupied at t",
        description="From the schema's [robot] footprint and control period, each action's "
        "(v, w) and the grid's ring and sector edges, compute a sound over-approximation of "
        "the grid cells the footprint sweeps within the horizon, and write one spec per "
        "group of actions with the same swept set (footprint-ACTION.toml), each with a "
        "[repair] that takes an action whose own swept set is clear.",
        epilog="Exit codes: 0 written, 2 bad input (nothing written).",
    )
    f.add_argument(
        "-s",
        "--schema",
        required=True,
        action="append",
        metavar="NAME|FILE",
        help="schema (repeatable: schemas with the same robot, grid and actions share files)",
    )
    f.add_argument(
        "--tag",
        action="append",
        default=[],
        metavar="TAG",
        help="only actions with this tag get a spec (repeatable; default: every moving "
        "action); the others stay allowed everywhere, so repairs may use them unguarded",
    )
    f.add_argument(
        "--action",
        action="append",
        default=[],
        metavar="NAME",
        help="only the spec of the swept set this action belongs to (repeatable)",
    )
    f.add_argument(
        "--horizon",
        type=float_option(low=0.0, low_open=True),
        metavar="S",
        help="seconds each action is held (default: the schema's control period)",
    )
    f.add_argument(
        "--margin",
        type=float_option(low=0.0, high=1.0),
        default=0.0,
        metavar="M",
        help="metres of clearance kept around the moving footprint (default 0)",
    )
    f.add_argument(
        "-o",
        "--output",
        required=True,
        type=Path,
        metavar="FILE.toml|DIR",
        help="FILE.toml: the one spec file (the run must give exactly one: see --action); "
        "otherwise a folder to write the spec files into (created if missing; existing "
        "footprint-*.toml files there are replaced)",
    )
    f.set_defaults(func=_footprint)


def _footprint(args) -> ExitCode:
    from ..model import load_schema
    from ..specgen import footprint_specs

    single = args.output.suffix == ".toml"  # a file; anything else is a folder
    if single:
        out = check_output_path(args.output, option="-o")
    else:
        out = check_output_dir(args.output, option="-o")
    schemas = [load_schema(s) for s in args.schema]
    files, swept = footprint_specs(
        schemas,
        horizon=args.horizon,
        margin=args.margin,
        tags=tuple(args.tag),
        actions=tuple(args.action),
    )
    if not files:
        raise InputError(f"no action of schema {schemas[0].name!r} moves: nothing to forbid")
    if single:
        if len(files) != 1:
            raise InputError(
                f"this run gives {len(files)} spec files ({', '.join(files)}; a spec has one "
                "forbidden set, so one per swept set), not one",
                where="-o",
                fix="pass a folder, or choose one with --action NAME",
            )
        [text] = files.values()
        atomic_write_text(out, text)
    else:
        check_output_dir(out, option="-o", create=True)  # only once everything is computed
        for name, text in files.items():
            atomic_write_text(out / name, text)
    for s in swept:
        over = len(s.over_approximated)
        unseen = "; also sweeps behind the field of view (unseen)" if s.unobserved else ""
        print(
            f"{s.action}: {len(s.cells)} cells ({over} over-approximated: not reached by a "
            f"dense sample of the sweep){unseen}"
        )
    print(f"wrote {len(files)} spec files to {out}")
    return ExitCode.OK
