"""JSON: canonical bytes and their hashes, and the reader for untrusted JSON."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re

from ..exceptions import InputError
from ._read import open_regular, read_input

__all__ = [
    "canonical_json",
    "file_sha256",
    "nan_to_null",
    "parse_json",
    "read_json",
    "sha256_hex",
]


def canonical_json(obj) -> bytes:
    """JSON with sorted keys and no whitespace: the bytes that hashes are taken over."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def sha256_hex(data: bytes) -> str:
    """``"sha256:"`` followed by the hex digest of ``data``."""
    return "sha256:" + hashlib.sha256(data).hexdigest()


def file_sha256(path: str | os.PathLike[str], *, kind: str = "input") -> str:
    """``"sha256:"`` hash of a regular file's bytes, read in blocks (a FIFO is refused)."""
    h = hashlib.sha256()
    with open_regular(path, kind=kind) as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return "sha256:" + h.hexdigest()


_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')


def _reject_constant(name: str):
    raise ValueError(f"{name} is not allowed")


class _OutOfRange(ValueError):
    def __init__(self, text: str) -> None:
        super().__init__(f"number {text[:40]} is out of range")
        self.text = text


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e400 reads as inf
        raise _OutOfRange(text)
    return value


def _position(raw: bytes, literal: str) -> str | None:
    """``line:column`` of the number ``literal`` in ``raw`` (first occurrence), for messages."""
    m = re.search(rb"(?<![\w.+-])" + re.escape(literal.encode()) + rb"(?![\w.])", raw)
    if m is None:
        return None
    line = raw.count(b"\n", 0, m.start()) + 1
    column = m.start() - raw.rfind(b"\n", 0, m.start())
    return f"{line}:{column}"


def _unique_keys(pairs):
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        dup = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise ValueError(f"key {dup!r} appears twice")
    return out


def parse_json(data: bytes | str, *, max_depth: int | None = None):
    """Parse untrusted JSON: ``NaN``/``Infinity``, numbers out of float range (``1e400``),
    duplicate keys and deep nesting are refused.

    The nesting depth is measured on the bytes before parsing (brackets outside
    strings), so a file nested 200,000 deep costs one vectorised pass, not a
    recursion. The limit is :data:`xain_verify._limits.MAX_JSON_DEPTH` by default.

    Raises
    ------
    InputError
        With ``line:column`` for a syntax error.
    """
    import numpy as np

    from .._limits import MAX_JSON_DEPTH

    limit = MAX_JSON_DEPTH if max_depth is None else max_depth
    raw = data.encode("utf-8") if isinstance(data, str) else data
    bare = np.frombuffer(_JSON_STRING.sub(b'""', raw), dtype=np.uint8)
    step = np.isin(bare, (ord("["), ord("{"))).astype(np.int32) - np.isin(
        bare, (ord("]"), ord("}"))
    )
    if bare.size and int(np.cumsum(step).max()) > limit:
        raise InputError(f"JSON nested more than {limit} deep", fix="this is not a file we wrote")
    try:
        return json.loads(
            raw,
            parse_constant=_reject_constant,
            parse_float=_finite_float,
            object_pairs_hook=_unique_keys,
        )
    except json.JSONDecodeError as exc:
        raise InputError(
            f"not valid JSON ({exc.msg})",
            where=f"{exc.lineno}:{exc.colno}",
            fix="the file may be truncated; regenerate it",
        ) from None
    except UnicodeDecodeError:
        raise InputError("not UTF-8 JSON") from None
    except _OutOfRange as exc:
        raise InputError(
            f"{exc} (beyond float64)", where=_position(raw, exc.text), fix="write finite numbers"
        ) from None
    except ValueError as exc:  # NaN / Infinity literals, duplicate keys, 5000 digits
        raise InputError(f"{exc} in JSON", fix="write plain JSON with finite numbers") from None
    except RecursionError:
        raise InputError(f"JSON nested more than {limit} deep") from None


def nan_to_null(obj):
    """``obj`` with every float NaN (a mean over nothing) replaced by None, for JSON."""
    if isinstance(obj, float) and math.isnan(obj):
        return None
    if isinstance(obj, dict):
        return {k: nan_to_null(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [nan_to_null(v) for v in obj]
    return obj


def read_json(
    path: str | os.PathLike[str], *, kind: str, max_bytes: int, max_depth: int | None = None
):
    """A JSON file read by :func:`~._read.read_input` (a regular file, under ``max_bytes``)
    and parsed by :func:`parse_json`; errors name ``path``."""
    data = read_input(path, kind=kind, max_bytes=max_bytes)
    try:
        return parse_json(data, max_depth=max_depth)
    except InputError as exc:
        raise exc.located(path=path) from None
