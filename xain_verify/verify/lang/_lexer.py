"""Tokens of the spec language: a fixed ASCII character set, and the input limits.

The limits keep every input cheap: the tokenizer, parser and binder are linear
in the text, and every exact number stays small (``1e999999999`` is refused
from its text, before ``10**999999999`` could be built).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

from ..._limits import (
    MAX_CONSTANT_MAGNITUDE,
    MAX_EXPRESSION_LENGTH,
    MAX_NUMBER_DIGITS,
    MIN_CONSTANT_MAGNITUDE,
)
from ...exceptions import ParseError

__all__ = [
    "KEYWORDS",
    "ParseError",
    "Source",
    "Token",
    "constant_bits",
    "magnitude_problem",
    "read_number",
    "tokenize",
]


KEYWORDS = {"and", "or", "not", "in", "true", "false"}
# Python words that have no meaning here: a clear message instead of "unknown name".
_PYTHON_WORDS = {
    "lambda", "import", "from", "def", "class", "for", "while", "if", "else", "elif",
    "return", "yield", "exec", "eval", "compile", "open", "getattr", "setattr", "globals",
    "locals", "vars", "is", "with", "as", "try", "except", "raise", "del", "pass", "global",
    "nonlocal", "assert", "async", "await", "None", "True", "False",
}  # fmt: skip
_TOKEN_RE = re.compile(
    r"""
    (?P<ws>[ \t\r\n]+)
  | (?P<num>[0-9]+(?:\.[0-9]+)?(?:[eE][+-]?[0-9]+)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>\.\.|<=|>=|==|!=|[-+*/<>()\[\]{},:|&])
    """,
    re.VERBOSE | re.ASCII,
)
_BAD_CHARS = {
    ".": "attribute access ('.') is not part of the spec language",
    "'": "strings are not part of the spec language",
    '"': "strings are not part of the spec language",
    "=": "'=' is not an operator; compare with '=='",
    "!": "use 'not' for negation",
    "%": "'%' is not an operator",
    "@": "'@' is not an operator",
    ";": "';' is not allowed: a condition is one expression",
    "\\": "'\\' is not allowed",
    "#": "comments are not allowed inside an expression",
    "^": "'^' is not an operator",
    "~": "'~' is not an operator; use 'not' or set difference 'actions - A'",
    "`": "backquotes are not allowed",
    "$": "'$' is not allowed",
    "?": "'?' is not allowed",
}


# The limits that keep every input cheap are in xain_verify._limits.

_NUMBER_RE = re.compile(r"([0-9]+)(?:\.([0-9]+))?(?:[eE]([+-]?)([0-9]+))?", re.ASCII)


def magnitude_problem(value: Fraction) -> str | None:
    """Why ``value`` is not a usable constant (out of range), or None."""
    if value != 0 and not MIN_CONSTANT_MAGNITUDE <= abs(value) <= MAX_CONSTANT_MAGNITUDE:
        return "is out of range: a constant is 0 or between 1e-50 and 1e40 in magnitude"
    return None


def read_number(text: str) -> tuple[Fraction | None, str | None]:
    """``(value, None)`` for a number literal within the limits, else ``(None, problem)``.

    The digit and exponent limits are checked on the text, before any exact
    arithmetic: ``1e999999999`` is refused without building ``10**999999999``.
    """
    m = _NUMBER_RE.fullmatch(text)
    if m is None:  # pragma: no cover - the tokenizer only produces matching text
        return None, "is not a number"
    whole, frac, sign, exp = m.group(1), m.group(2) or "", m.group(3), m.group(4)
    if len(whole) + len(frac) > MAX_NUMBER_DIGITS:
        return None, f"has more than {MAX_NUMBER_DIGITS} digits"
    exp = (exp or "0").lstrip("0") or "0"
    if len(exp) > 4:
        return None, "is out of range: a constant is 0 or between 1e-50 and 1e40 in magnitude"
    e = int(exp) * (-1 if sign == "-" else 1) - len(frac)
    value = Fraction(int(whole + frac)) * Fraction(10) ** e
    problem = magnitude_problem(value)
    return (None, problem) if problem else (value, None)


def constant_bits(q: Fraction) -> int:
    """Size of an exact constant: bits of its numerator plus bits of its denominator."""
    return q.numerator.bit_length() + q.denominator.bit_length()


@dataclass(frozen=True)
class Token:
    kind: Literal["num", "name", "op", "kw", "end"]
    text: str
    pos: int  # offset into the expression text


class Source:
    """An expression's text, with a mapping from offsets to file line:column."""

    def __init__(
        self, text: str, *, path=None, locate: Callable[[int], tuple[int, int]] | None = None
    ) -> None:
        self.text = text
        self.path = path
        self.locate = locate  # offset -> (line, col) in the file, or None

    def where(self, pos: int) -> str:
        if self.locate is not None:
            line, col = self.locate(pos)
        else:
            before = self.text[:pos]
            line = before.count("\n") + 1
            col = pos - (before.rfind("\n") + 1) + 1
        return f"{line}:{col}"

    def error(self, pos: int, problem: str, fix: str | None = None) -> ParseError:
        return ParseError(problem, path=self.path, where=self.where(pos), fix=fix)


def tokenize(src: Source) -> list[Token]:
    text, pos, out = src.text, 0, []
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise src.error(
            MAX_EXPRESSION_LENGTH,
            f"expression longer than {MAX_EXPRESSION_LENGTH} characters",
            fix="split the condition, or use count()/any() over cell ranges",
        )
    if "__" in text:
        raise src.error(text.index("__"), "names with '__' are not part of the spec language")
    while pos < len(text):
        if text.startswith("**", pos) or text.startswith("//", pos) or text.startswith(":=", pos):
            raise src.error(pos, f"{text[pos : pos + 2]!r} is not an operator")
        m = _TOKEN_RE.match(text, pos)
        if m is None:
            ch = text[pos]
            raise src.error(pos, _BAD_CHARS.get(ch, f"unexpected character {ch!r}"))
        kind = m.lastgroup
        word = m.group()
        if kind == "name":
            if word in _PYTHON_WORDS:
                raise src.error(pos, f"{word!r} is Python, not part of the spec language")
            if word in KEYWORDS:
                kind = "kw"
        if (
            kind == "num"
            and m.end() < len(text)
            and (text[m.end()].isalpha() or text[m.end()] == "_")
        ):
            raise src.error(pos, f"bad number {text[pos : m.end() + 1]!r}")
        if kind != "ws":
            out.append(Token(kind, word, pos))
        pos = m.end()
    out.append(Token("end", "", len(text)))
    return out
