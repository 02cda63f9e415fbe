"""Atomic writes: a temporary file in the same folder, fsync, rename; never a half file."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from ..exceptions import InputError
from ._outputs import record_output

__all__ = ["atomic_open", "atomic_write_bytes", "atomic_write_text"]


def _new_file_mode(path: Path) -> int:
    """The mode ``open(path, "w")`` would leave: the old file's, or 0o666 under the umask."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename.

    A reader never sees a half-written file, and a failed write leaves the
    previous file untouched. The file gets the mode a plain ``open()`` gives
    (``mkstemp`` alone would leave 0600).
    """
    with atomic_open(path) as fh:
        fh.write(data)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str]):
    """A binary file to stream an output into; it replaces ``path`` only on success.

    Like :func:`atomic_write_bytes` (temporary file in the same folder, fsync,
    rename, the mode ``open()`` gives), for outputs too large to build in memory.
    An exception inside the block (Ctrl-C included) removes the temporary file.
    Inside an :func:`~._outputs.output_transaction` the file is recorded, so a
    command that fails later removes it (or restores what it replaced).
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise InputError(
            "the output folder does not exist",
            path=path,
            fix=f"create {directory} first or choose another output path",
        )
    mode = _new_file_mode(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fchmod(fh.fileno(), mode)
            os.fsync(fh.fileno())
        record_output(path)  # the command's transaction keeps what path holds now
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))
