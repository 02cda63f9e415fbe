"""TOML data files: the size-capped reader, the checked table reader, error positions."""

from __future__ import annotations

import math
import os
import re
import tomllib
from pathlib import Path

from .._limits import MAX_TOML_BYTES
from ..exceptions import InputError
from ._read import read_input

__all__ = ["TableReader", "read_toml", "toml_position"]


def read_toml(path: str | os.PathLike[str], *, kind: str) -> tuple[dict, str]:
    """Parse a TOML file; return its tables and its text (for error positions).

    Raises
    ------
    InputError
        If the file cannot be read, is not UTF-8 or is not valid TOML (with
        the line and column tomllib reports).
    """
    data = read_input(path, kind=kind, max_bytes=MAX_TOML_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{kind} file is not UTF-8", path=path) from None
    try:
        return tomllib.loads(text), text
    except RecursionError:
        raise InputError("arrays or tables nested too deeply", path=path) from None
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        where = f"{m.group(1)}:{m.group(2)}" if m else None
        raise InputError(f"not valid TOML ({exc})", path=path, where=where) from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits (int's str limit)
        raise InputError(
            f"a value cannot be read ({exc})".split(";")[0] + ")",
            path=path,
            fix="write numbers with fewer digits",
        ) from None


class TableReader:
    """Reads the tables of one parsed TOML file, key by key.

    Every problem is an :class:`InputError` naming the file and the dotted key
    (``features[3].kind``), and, when ``text`` (the file's source) is given,
    the ``line:column`` where the key is written. Unknown keys are refused, so
    a typo never passes silently as a default; numbers must be finite.

    Parameters
    ----------
    path : path-like
    data : dict
        The parsed tables.
    text : str, optional
        The file's text, for positions.
    roots : sequence of str
        Tables searched for a key's position, in order (a training config
        looks in ``profiles.NAME`` before the top level); ``""`` is the top level.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        data: dict,
        *,
        text: str | None = None,
        roots=("",),
    ) -> None:
        self.path = Path(path)
        self.data = data
        self.text = text
        self.roots = tuple(roots)

    def error(self, where: str, problem: str, fix: str | None = None) -> InputError:
        pos = None
        if self.text is not None:
            for root in self.roots:
                pos = toml_position(
                    self.text, f"{root}.{where}" if root and where else root or where
                )
                if pos is not None:
                    break
        place = f"{pos}: {where}" if pos and where else pos or where or None
        return InputError(problem, path=self.path, where=place, fix=fix)

    def table(self, t, where: str, allowed: set[str]) -> dict:
        """``t`` itself, checked to be a table with no keys outside ``allowed``."""
        if not isinstance(t, dict):
            raise self.error(where, "expected a table")
        for key in t:
            if key not in allowed:
                raise self.error(
                    f"{where}.{key}" if where else key,
                    "unknown key",
                    fix=f"use one of {', '.join(sorted(allowed))}",
                )
        return t

    def get(self, t: dict, key: str, kind, where: str, default=...):
        """``t[key]``, checked to be of ``kind`` (bools are not numbers); ``default`` if absent.

        Numbers must be finite (TOML's ``nan`` and ``inf`` are refused).
        """
        if key not in t:
            if default is ...:
                raise self.error(where, f"missing key {key!r}")
            return default
        value = t[key]
        numeric = kind in (int, float, (int, float))
        place = f"{where}.{key}" if where else key
        if not isinstance(value, kind) or (numeric and isinstance(value, bool)):
            raise self.error(place, f"expected {_KIND_NAMES[kind]}")
        if numeric and not math.isfinite(value):
            raise self.error(place, f"expected a finite number, got {value}")
        return value


_KEY = r'(?:[A-Za-z0-9_-]+|"[^"]*"|\'[^\']*\')'


def _key_parts(dotted: str) -> list[str]:
    """``a.b[2]."c d"`` -> ``["a", "b", "[2]", "c d"]``."""
    return [p.strip("\"'") for p in re.findall(r'"[^"]*"|\'[^\']*\'|\[\d+\]|[^.\[\]]+', dotted)]


def toml_position(text: str, dotted: str) -> str | None:
    """``"line:column"`` where the key ``dotted`` (``ppo.n_epochs``, ``features[3].kind``)
    is written in the TOML source ``text``, or ``None`` if it cannot be found.

    A best effort for messages only: it follows table headers (``[a.b]``,
    ``[[a]]`` with its occurrence index), dotted keys and inline tables; it
    never affects what is read.
    """
    target = _key_parts(dotted)
    if not target:
        return None
    table: list[str] = []
    counts: dict[tuple, int] = {}
    best = None  # (matched parts, line, column)
    for lineno, line in enumerate(text.splitlines(), 1):
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        m = re.match(rf"(\[\[?)\s*({_KEY}(?:\s*\.\s*{_KEY})*)\s*\]", stripped)
        if m:
            parts = _key_parts(m.group(2).replace(" ", ""))
            if m.group(1) == "[[":
                k = counts.get(tuple(parts), 0)
                counts[tuple(parts)] = k + 1
                parts = [*parts, f"[{k}]"]
            table = parts
            candidates = [(table, indent + 1)]
        else:
            m = re.match(rf"({_KEY}(?:\s*\.\s*{_KEY})*)\s*=", stripped)
            if not m:
                continue
            candidates = [([*table, *_key_parts(m.group(1).replace(" ", ""))], indent + 1)]
            # Keys of an inline table on this line: `a = { b = 1, c = 2 }`.
            for inner in re.finditer(rf"[{{,]\s*({_KEY})\s*=", stripped):
                candidates.append(
                    (
                        [*candidates[0][0], *_key_parts(inner.group(1))],
                        indent + inner.start(1) + 1,
                    )
                )
        for path, col in candidates:
            n = len(path)
            if target[:n] == path and (best is None or n > best[0]):
                best = (n, lineno, col)
    if best is None:
        return None
    return f"{best[1]}:{best[2]}"


_KIND_NAMES = {
    (int, float): "a number",
    float: "a number",
    str: "a string",
    int: "an integer",
    list: "an array",
    dict: "a table",
}
