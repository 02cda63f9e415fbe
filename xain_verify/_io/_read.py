"""The one reader of input files: regular files only, read whole under a size cap.

Every file a command reads (trees, reports, certificates, specs, scenarios,
schemas, configs, expert zips, exports, records) comes through
:func:`read_input`. The file is opened without blocking and checked on the open
descriptor (no race between the check and the read): a FIFO, a device such as
``/dev/zero`` or a folder is refused at once, and a file over its cap is
refused before a byte is read, so no input hangs a command or fills memory.
"""

from __future__ import annotations

import contextlib
import os
import stat

from ..exceptions import InputError

__all__ = ["open_regular", "read_input"]

_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
_FLAGS |= getattr(os, "O_CLOEXEC", 0)


def _size_text(n: int) -> str:
    return f"{n / 2**20:.0f} MiB" if n >= 2**20 else f"{n:,} bytes"


@contextlib.contextmanager
def open_regular(path: str | os.PathLike[str], *, kind: str, max_bytes: int | None = None):
    """A binary file object on ``path``, which must be a regular file (of at most ``max_bytes``).

    Opened with ``O_NONBLOCK``, so that opening a FIFO with no writer returns
    at once and is then refused; the type and size are read from the open
    descriptor.

    Raises
    ------
    InputError
        Naming the file: it cannot be opened, is not a regular file, or is too large.
    """
    try:
        fd = os.open(os.fspath(path), _FLAGS)
    except OSError as exc:
        raise InputError(f"cannot read the {kind} file ({exc.strerror})", path=path) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            what = (
                "a folder, not a regular file" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            )
            raise InputError(
                f"the {kind} file is {what}", path=path, fix=f"give the {kind} file itself"
            )
        if max_bytes is not None and st.st_size > max_bytes:
            raise InputError(
                f"the {kind} file is {_size_text(st.st_size)}, over the limit of "
                f"{_size_text(max_bytes)}",
                path=path,
                fix=f"this is not a {kind} file xain-verify wrote",
            )
        os.set_blocking(fd, True)
        fh = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with fh:
        yield fh


def read_input(path: str | os.PathLike[str], *, kind: str, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    ``kind`` names the file in messages (``"report"``, ``"tree"``). A file
    that grows past the cap while it is read is refused too.

    Raises
    ------
    InputError
        See :func:`open_regular`; also a read error.

    Examples
    --------
    >>> from xain_verify._io import read_input
    >>> read_input("/dev/zero", kind="report", max_bytes=1024)
    Traceback (most recent call last):
    ...
    xain_verify.exceptions.InputError: /dev/zero: the report file is not a regular file; give the report file itself
    """
    with open_regular(path, kind=kind, max_bytes=max_bytes) as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise InputError(f"cannot read the {kind} file ({exc.strerror})", path=path) from None
    if len(data) > max_bytes:
        raise InputError(f"the {kind} file is over the limit of {_size_text(max_bytes)}", path=path)
    return data
