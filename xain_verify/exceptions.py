"""Errors and exit codes shared by every xain-verify command.

Every command exits with one of :class:`ExitCode`. Errors a user can cause
(bad files, bad arguments) are :class:`InputError`; the CLI prints them as one
line, ``FILE: PLACE: PROBLEM; FIX``, and exits with 2, never with a traceback.
The error classes every command shares are defined here; a package adds its own
only as a subclass of these (``simtest.strategies.InvalidArgument`` is an
:class:`InputError` and hypothesis's ``InvalidArgument``; ``simtest.PropertyFailure``
an ``AssertionError``, what pytest reports as a failed test).
"""

from __future__ import annotations

import enum
import os

__all__ = [
    "ExitCode",
    "InputError",
    "InternalCheckError",
    "ParameterError",
    "ParseError",
    "UndecidedError",
    "XainError",
]


class ExitCode(enum.IntEnum):
    """Process exit codes, the same for every command."""

    OK = 0  # success, or every spec certified
    VIOLATED = 1  # a property is violated (a witness was found and replayed)
    BAD_INPUT = 2  # bad input or usage
    UNDECIDED = 3  # a solver timeout or `unknown`: nothing was certified


class XainError(Exception):
    """Base class of the errors that the CLI maps to an exit code."""

    exit_code: ExitCode = ExitCode.BAD_INPUT


class InputError(XainError, ValueError):
    """A file, argument or parameter that cannot be used as given.

    Parameters
    ----------
    problem : str
        What is wrong, in a few words.
    path : str or os.PathLike, optional
        The file the problem is in.
    where : str, optional
        The place in the file: ``line:column``, a key such as ``nodes.threshold[4]``.
    fix : str, optional
        What the user can do about it.
    """

    exit_code = ExitCode.BAD_INPUT

    def __init__(
        self,
        problem: str,
        *,
        path: str | os.PathLike[str] | None = None,
        where: str | None = None,
        fix: str | None = None,
    ) -> None:
        self.problem = problem
        self.path = None if path is None else os.fspath(path)
        self.where = where
        self.fix = fix
        super().__init__(self._line())

    def _line(self) -> str:
        head = ":".join(p for p in (self.path, self.where) if p)
        text = f"{head}: {self.problem}" if head else self.problem
        if self.fix:
            text += f"; {self.fix}"
        # One line, whatever the parts contain.
        return " ".join(text.split())

    def located(self, *, path=None, where=None) -> InputError:
        """Return a copy of this error with the file and place filled in where missing."""
        return InputError(
            self.problem,
            path=self.path or path,
            where=self.where or where,
            fix=self.fix,
        )


class UndecidedError(XainError):
    """A verification query the solver could not decide (timeout or unknown)."""

    exit_code = ExitCode.UNDECIDED


class ParseError(InputError):
    """A spec expression that does not tokenize, parse or type-check."""


class ParameterError(InputError):
    """A spec parameter override that cannot be used.

    The place is the override itself, ``SPEC.NAME=VALUE``: the error points at
    what the caller wrote (the CLI shows it as ``--param SPEC.NAME=VALUE``),
    not at the spec file.

    Parameters
    ----------
    problem : str
    key : str
        ``SPEC.NAME``.
    value : object
        The value as given (a string from the command line, or a Python value).
    fix : str, optional
    """

    def __init__(self, problem: str, *, key: str, value, fix: str | None = None) -> None:
        self.key = key
        self.value = value
        shown = value if isinstance(value, str) else repr(value)
        super().__init__(problem, where=f"{key}={shown}", fix=fix)


class InternalCheckError(XainError):
    """A witness that does not replay: a bug in xain-verify, never a pass."""

    exit_code = ExitCode.UNDECIDED
