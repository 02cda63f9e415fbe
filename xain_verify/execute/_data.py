"""What travels to workers: plain data only, and the versions both sides must share.

Batch arguments and shared values are *plain*: None, bools, numbers, strings,
bytes, and lists, tuples and string-keyed dicts of them, checked before
anything is sent. A policy or a world travels as its file's bytes
(:func:`file_data`) wrapped in a :class:`Load` naming the registered loader
that rebuilds it on the worker with the project's own reader and its caps.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import socket
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from .._io import read_input, safe_filename
from .._limits import MAX_TOML_BYTES
from .._version import __version__
from ..exceptions import InputError

__all__ = ["PROTOCOL", "Load", "check_plain", "file_data", "fingerprint", "versions"]

#: The version of what driver and workers exchange (envelopes, batches, outcomes).
PROTOCOL = 1
_SCHEMAS = Path(__file__).resolve().parents[1] / "model" / "schemas"


@dataclass(frozen=True)
class Load:
    """A shared value rebuilt on each worker by the registered loader ``loader``.

    Attributes
    ----------
    loader : str
        A name registered with :func:`~xain_verify.execute.loader`.
    data : plain
        What the loader reads (e.g. ``{"file": name, "bytes": ...}``).
    local : object, optional
        The object itself, already loaded by the driver: the in-process
        backend (``jobs=1``) uses it instead of loading ``data`` again. It is
        never sent to a worker.
    """

    loader: str
    data: object
    local: object = field(default=None, compare=False, repr=False)


def file_data(path, *, kind: str, max_bytes: int, name: str | None = None) -> dict:
    """A file as plain data, ``{"file": name, "bytes": ...}``, read within ``max_bytes``."""
    data = read_input(path, kind=kind, max_bytes=max_bytes)
    return {"file": os.fspath(path) if name is None else name, "bytes": data}


def check_plain(value, where: str = "value", depth: int = 0) -> None:
    """Refuse anything but plain data (no object crosses to a worker)."""
    if depth > 32:
        raise TypeError(f"{where}: nested too deeply to send to a worker")
    kind = type(value)  # exact types: a numpy scalar is not plain
    if value is None or kind in (bool, int, str, bytes):
        return
    if kind is float:
        if not math.isfinite(value):
            raise TypeError(f"{where}: non-finite number {value!r}")
        return
    if kind in (list, tuple):
        for i, v in enumerate(value):
            check_plain(v, f"{where}[{i}]", depth + 1)
        return
    if kind is dict:
        for k, v in value.items():
            if type(k) is not str:
                raise TypeError(f"{where}: a key that is not a string ({k!r})")
            check_plain(v, f"{where}.{k}", depth + 1)
        return
    raise TypeError(f"{where}: {type(value).__name__} is not plain data; send its file instead")


def _feed(h, value) -> None:
    # A tagged, length-prefixed encoding: equal fingerprints mean equal plain values.
    if value is None or isinstance(value, bool):
        h.update(b"N" if value is None else (b"T" if value else b"F"))
    elif isinstance(value, int):
        h.update(b"i%d;" % value)
    elif isinstance(value, float):
        h.update(b"f" + value.hex().encode() + b";")
    elif isinstance(value, str | bytes):
        raw = value.encode() if isinstance(value, str) else value
        h.update((b"s" if isinstance(value, str) else b"b") + b"%d:" % len(raw) + raw)
    elif isinstance(value, list | tuple):
        h.update(b"l%d:" % len(value))
        for v in value:
            _feed(h, v)
    else:
        h.update(b"d%d:" % len(value))
        for k in sorted(value):
            _feed(h, k)
            _feed(h, value[k])


def fingerprint(value) -> str:
    """``sha256:`` of a plain value (batch keys, shared-value identities)."""
    h = hashlib.sha256()
    _feed(h, value)
    return "sha256:" + h.hexdigest()


@functools.cache
def _versions() -> tuple:
    h = hashlib.sha256()
    for path in sorted(_SCHEMAS.glob("*.toml")):
        h.update(
            path.name.encode() + b"\0" + read_input(path, kind="schema", max_bytes=MAX_TOML_BYTES)
        )
    return (("xain-verify", __version__), ("protocol", PROTOCOL), ("schemas", h.hexdigest()[:16]))


def versions() -> dict:
    """What a worker must share with the driver: the package, the protocol and the schemas."""
    return dict(_versions())


def version_mismatch(driver: dict) -> str | None:
    """The refusal line for a worker whose versions differ from the driver's, else None."""
    ours = versions()
    if ours == driver:
        return None
    diff = ", ".join(
        f"{k} {ours.get(k)!r} (driver: {driver.get(k)!r})"
        for k in sorted(set(ours) | set(driver))
        if ours.get(k) != driver.get(k)
    )
    return (
        f"refused: the worker on {socket.gethostname()} (pid {os.getpid()}) runs {diff}; "
        "install the driver's xain-verify on every node"
    )


_SCRATCH: dict = {}


def materialize(data: dict) -> Path:
    """Write ``{"file", "bytes"}`` to a private temporary file, so the project's own
    file readers (their caps, their checks) read it; the same content, the same file."""
    if not (isinstance(data, dict) and isinstance(data.get("bytes"), bytes)):
        raise InputError("a file sent to a worker is malformed", fix="this is a bug; report it")
    if "dir" not in _SCRATCH or _SCRATCH.get("pid") != os.getpid():
        _SCRATCH.update(dir=Path(tempfile.mkdtemp(prefix="xain-execute-")), pid=os.getpid())
    digest = hashlib.sha256(data["bytes"]).hexdigest()[:32]
    name = safe_filename(os.path.basename(str(data.get("file", "file"))))[-100:] or "file"
    path = _SCRATCH["dir"] / digest / name
    if not path.exists():
        path.parent.mkdir(exist_ok=True)
        tmp = path.with_name(path.name + ".part")
        tmp.write_bytes(data["bytes"])
        tmp.replace(path)
    return path


def relocated(exc: InputError, data: dict) -> InputError:
    """``exc`` with the sender's file name in place of the worker's private copy."""
    return InputError(exc.problem, path=str(data.get("file")), where=exc.where, fix=exc.fix)
