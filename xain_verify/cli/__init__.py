"""The ``xain-verify`` command line.

Each pipeline stage contributes its subcommands from a module of its own
(``_model.py``: import/show/export, ...). A module exposes ``register(subparsers)``
that adds its parsers and sets ``func`` to a callable ``func(args) -> ExitCode``.
Errors a user can cause are :class:`~xain_verify.exceptions.XainError`; they are
printed as one line on stderr and mapped to their exit code, never a traceback.

argparse (standard library) is used instead of click: the CLI is small, and
the core install stays at numpy, scikit-learn, z3-solver and skops.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .._version import __version__
from ..exceptions import ExitCode, XainError

__all__ = ["build_parser", "main"]

#: Modules that add subcommands, in the order they are listed in ``--help``.
_COMMAND_MODULES = ["_model", "_train", "_check", "_sim", "_simtest"]


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as exit code 2 and a one-line message."""

    def error(self, message: str):
        self.exit(ExitCode.BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="xain-verify",
        description="Extract, verify, repair and test decision-tree navigation policies.",
        epilog="Exit codes: 0 success/certified, 1 property violated, 2 bad input or usage, "
        "3 undecided (solver timeout or unknown).",
    )
    parser.add_argument("--version", action="version", version=f"xain-verify {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in _COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; return (and, as a script, exit with) its :class:`ExitCode`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except XainError as exc:
        print(f"xain-verify {args.command}: error: {exc}", file=sys.stderr)
        return int(exc.exit_code)
    except KeyboardInterrupt:
        print(f"xain-verify {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `xain-verify export ... | head`
        sys.stderr.close()
        return int(ExitCode.OK)
    return int(ExitCode.OK if code is None else code)
