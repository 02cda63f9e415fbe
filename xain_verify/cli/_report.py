"""``report``: one self-contained HTML page for a check report (see :mod:`xain_verify.report`)."""

from __future__ import annotations

from pathlib import Path

from .._io import atomic_write_text, check_output_path, printable
from ..exceptions import ExitCode
from . import add_root_option


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="an HTML page of a check report: witnesses drawn, paths, replays, eval figures",
        description="Write one self-contained HTML file (no network access) for a JSON report "
        "of `check`: the verdict per tree and spec with the spec's text; per violation the "
        "leaf's path as rules, the witness as the robot's polar grid in every frame (moving "
        "cells marked), the goal, the tree's action against the forbidden ones and the "
        "minimal tree view; with --replay the replayed scenes (`replay --save DIR`), with "
        "--eval Table-I rows and trajectory thumbnails (`eval --json FILE`).",
        epilog="Exit codes: 0 written, 2 bad input (a report of another format or version, a "
        "tree that is not the checked one, an eval file of another tree, a folder without "
        "replays).",
    )
    p.add_argument("report", type=Path, metavar="REPORT.json", help="JSON report of `check`")
    p.add_argument(
        "--eval",
        action="append",
        default=[],
        type=Path,
        metavar="EVAL.json",
        help="results of `eval --json` for a checked tree (repeatable)",
    )
    p.add_argument("--replay", type=Path, metavar="DIR", help="folder of `replay --save DIR`")
    p.add_argument(
        "--tree",
        action="append",
        default=[],
        type=Path,
        metavar="TREE",
        help="a checked tree (default: the path the report records)",
    )
    p.add_argument(
        "-s", "--schema", metavar="NAME|FILE", help="schema for trees over an unshipped schema"
    )
    p.add_argument("--title", help="the page's title")
    add_root_option(p, "report")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the .html file to write")
    p.set_defaults(func=_report)


def write_html(path, html: str, *, file=None) -> None:
    """Write the page atomically and say so (shared by ``report`` and ``check --html``)."""
    atomic_write_text(path, html)
    print(f"wrote {printable(path)} ({len(html.encode()) / 1e6:.2f} MB)", file=file)


def _report(args) -> ExitCode:
    from ..report import render_report

    inputs = [args.report, *args.eval, *args.tree]
    if args.schema is not None and Path(args.schema).suffix:
        inputs.append(Path(args.schema))
    output = check_output_path(args.output, inputs=inputs, option="-o")
    html = render_report(
        args.report,
        trees=args.tree,
        evals=args.eval,
        replays=args.replay,
        schema=args.schema,
        title=args.title,
        root=args.root,
    )
    write_html(output, html)
    return ExitCode.OK
