"""The ``xain-verify`` command line.

Each pipeline stage contributes its subcommands from a module of its own
(``_model.py``: import/show/export, ...). A module exposes ``register(subparsers)``
that adds its parsers and sets ``func`` to a callable ``func(args) -> ExitCode``.

:func:`main` is the one error boundary of every command:

* errors a user can cause (:class:`~xain_verify.exceptions.XainError`, OS
  errors, inputs nested too deep, a missing optional extra) print one line
  ``FILE: PLACE: PROBLEM; FIX`` on stderr and exit with their code (2), never
  with a traceback;
* Ctrl-C exits 130; outputs are written by temp file and rename, so none is
  left half-written, and each command runs in an output transaction
  (:func:`~xain_verify._io.output_transaction`): after exit 2, 3 or 130 no
  file or folder it created is left, and a file it replaced is restored;
* anything else is a bug: exit 3, "nothing certified", so that a crash can never
  read as "certified" (0) or "violated" (1); ``--debug`` shows the traceback.

Numeric options are parsed by the typed converters below (:func:`int_option`,
:func:`float_option`), so ``--seed -1`` or ``--timeout nan`` is a usage error
(exit 2) before any work starts.

argparse (standard library) is used instead of click: the CLI is small, and
the core install stays at numpy, scikit-learn, z3-solver and skops.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import traceback
from pathlib import Path

from .._io import output_transaction, printable
from .._version import __version__
from ..exceptions import ExitCode, XainError

__all__ = ["EXIT_INTERRUPTED", "build_parser", "float_option", "int_option", "main"]

#: Modules that add subcommands, in the order they are listed in ``--help``.
_COMMAND_MODULES = [
    "_model",
    "_train",
    "_check",
    "_certificate",
    "_repair",
    "_sim",
    "_simtest",
    "_deploy",
    "_specgen",
    "_report",
]

#: Exit code after Ctrl-C (128 + SIGINT, the shell convention).
EXIT_INTERRUPTED = 130

#: The optional extra that provides each third-party module, for "install ..." hints.
_EXTRAS = {
    "gymnasium": "sim",
    "pybullet": "sim",
    "matplotlib": "sim",
    "hypothesis": "sim",
    "torch": "train",
    "stable_baselines3": "train",
    "tqdm": "train",
    "rich": "train",
    "cvc5": "cvc5",
    "onnx": "deploy",
    "onnxruntime": "deploy",
    "ray": "ray",
}


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as exit code 2 and a one-line message."""

    def error(self, message: str):
        self.exit(ExitCode.BAD_INPUT, f"{self.prog}: error: {printable(message)}\n")


def add_root_option(p, document: str) -> None:
    """``--root DIR``: where the files a report or certificate names may be opened."""
    p.add_argument(
        "--root",
        type=Path,
        action="append",
        metavar="DIR",
        help=f"open the files the {document} names only under DIR (repeatable; default: the "
        f"{document}'s folder; the installed package is always allowed)",
    )


def int_option(*, low: int | None = None, high: int | None = None):
    """An argparse ``type`` for an integer option within ``[low, high]``."""

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        _check_range(value, low, high)
        return value

    parse.__name__ = "integer"
    return parse


def float_option(*, low: float | None = None, high: float | None = None, low_open: bool = False):
    """An argparse ``type`` for a finite number in ``[low, high]`` (``(low, high]`` if ``low_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if low_open and low is not None and value <= low:
            raise argparse.ArgumentTypeError(f"must be more than {low:g}, got {text}")
        _check_range(value, low, high)
        return value

    parse.__name__ = "number"
    return parse


def _check_range(value, low, high) -> None:
    if low is not None and value < low:
        raise argparse.ArgumentTypeError(f"must be at least {low:,}, got {value}")
    if high is not None and value > high:
        raise argparse.ArgumentTypeError(f"must be at most {high:,}, got {value}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="xain-verify",
        description="Extract, verify, repair and test decision-tree navigation policies.",
        epilog="Exit codes: 0 success/certified, 1 property violated, 2 bad input or usage, "
        "3 undecided (solver timeout or unknown) or internal error: nothing certified; "
        "130 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"xain-verify {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an internal error"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in _COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    for command in sub.choices.values():  # `--debug` after the command name works too
        command.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS
        )
    return parser


def _say(command: str, text: str) -> None:
    # One line, control characters escaped: messages echo file content.
    line = " ".join(printable(text).split())
    print(f"xain-verify {command}: error: {line}", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Run one command; return (and, as a script, exit with) its :class:`ExitCode`.

    ``argv=None`` means the process's own command line (the console script);
    then an interrupt ends the process at once with 130 (see :func:`_exit_now`).
    """
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (2), --help and --version (0)
        return exc.code if isinstance(exc.code, int) else int(ExitCode.BAD_INPUT)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    command = args.command
    try:
        with output_transaction() as outputs:  # nothing is left after exit 2, 3 or 130
            code = args.func(args)
            code = int(ExitCode.OK if code is None else code)
            if code in (ExitCode.OK, ExitCode.VIOLATED):
                outputs.commit()
    except XainError as exc:
        _say(command, str(exc))
        return int(exc.exit_code)
    except KeyboardInterrupt:
        print(f"xain-verify {command}: interrupted; no output left", file=sys.stderr)
        if argv is None:
            _exit_now(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `xain-verify export ... | head`
        sys.stderr.close()
        return int(ExitCode.OK)
    except ModuleNotFoundError as exc:
        top = (exc.name or "").partition(".")[0]
        if top not in _EXTRAS:
            return _internal(command, exc, args)
        extra = _EXTRAS[top]
        _say(
            command,
            f"{top} is not installed; install `xain-verify[{extra}]` (pip install -e '.[{extra}]')",
        )
        return int(ExitCode.BAD_INPUT)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        _say(command, f"{where}{exc.strerror or exc}; check the path and its permissions")
        return int(ExitCode.BAD_INPUT)
    except RecursionError:
        _say(command, "input nested too deeply to process; simplify the file")
        return int(ExitCode.BAD_INPUT)
    except MemoryError:
        _say(command, "out of memory; the input is too large for this machine")
        return int(ExitCode.BAD_INPUT)
    except Exception as exc:
        return _internal(command, exc, args)
    return code


def _exit_now(code: int) -> None:
    """End the process at once, skipping interpreter teardown.

    Tearing down torch, scikit-learn and friends takes seconds on a busy
    machine; after Ctrl-C the user wants the prompt back within a second.
    Nothing is lost: outputs are renamed into place only on success, and the
    temporary files of an interrupted write are already removed.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def _internal(command: str, exc: BaseException, args) -> int:
    """A bug: exit 3 (never 0 or 1, which a CI gate would read as a verdict)."""
    if getattr(args, "debug", False):
        traceback.print_exception(exc, file=sys.stderr)
    kind = type(exc).__name__
    _say(
        command,
        f"internal error ({kind}: {str(exc)[:200]}); nothing certified; "
        "rerun with --debug for the traceback and report it",
    )
    return int(ExitCode.UNDECIDED)
