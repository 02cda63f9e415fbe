"""The output transaction: a failed or interrupted command leaves no output behind.

Every file a command writes goes through :func:`~._atomic.atomic_open` (or is
announced with :func:`record_output`), and every output folder through
:func:`~._paths.check_output_dir`. While an :func:`output_transaction` is open
(the CLI opens one around each command) they are recorded:

* a new file is removed at rollback;
* a file that is replaced keeps its previous content under a hidden name
  (a hard link, so nothing is copied) and gets it back at rollback;
* a folder the command created is removed at rollback once it is empty again
  (a folder that held anything else is left alone, with that content).

:meth:`OutputTransaction.commit` makes the outputs final (the backups go);
leaving the ``with`` block by an exception (a ``KeyboardInterrupt`` included)
rolls back. Files are renamed into place as they are written, not at commit,
so a command can read back what it wrote; the transaction is about what is
left when the command ends, which is all of its outputs or none.

Decision (issue 23.6): outputs are kept on exit 0 and 1 (a violation is a
result), removed on 2, 3 and 130. The one exit-2 run that keeps them is
``check`` with some trees bad among several: its reports are complete (every
good tree's results and an error entry per bad tree) and it commits them
itself before it returns 2.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import shutil
import tempfile
from pathlib import Path

__all__ = [
    "OutputTransaction",
    "current_transaction",
    "output_transaction",
    "outside_transaction",
    "record_output",
]

_CURRENT: contextvars.ContextVar[OutputTransaction | None] = contextvars.ContextVar(
    "xain_verify_outputs", default=None
)


class OutputTransaction:
    """What one command wrote: new files and folders, and the backups of replaced files."""

    def __init__(self) -> None:
        self.files: list[Path] = []  # created by the command
        self.backups: dict[Path, Path] = {}  # replaced file -> its previous content
        self.folders: list[Path] = []  # created by the command, outermost first
        self.closed = False

    def _known(self, path: Path) -> bool:
        return path in self.backups or path in self.files

    def will_write(self, path: str | os.PathLike[str]) -> None:
        """Record ``path`` before it is created or replaced (keep what it holds now)."""
        path = Path(os.path.abspath(path))
        if self.closed or self._known(path):
            return
        if not os.path.lexists(path):
            self.files.append(path)
            return
        fd, backup = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".backup", dir=path.parent)
        os.close(fd)
        os.unlink(backup)
        try:
            os.link(path, backup)
        except OSError:  # no hard links here: copy
            shutil.copy2(path, backup)
        self.backups[path] = Path(backup)

    def made_folders(self, folders) -> None:
        """Record folders the command has just created (outermost first)."""
        if not self.closed:
            self.folders.extend(Path(os.path.abspath(f)) for f in folders)

    def commit(self) -> None:
        """Make every output final."""
        if self.closed:
            return
        self.closed = True
        for backup in self.backups.values():
            with contextlib.suppress(OSError):
                backup.unlink()

    def rollback(self) -> None:
        """Remove every new output and restore every replaced one."""
        if self.closed:
            return
        self.closed = True
        for path in reversed(self.files):
            with contextlib.suppress(OSError):
                path.unlink()
        for path, backup in self.backups.items():
            with contextlib.suppress(OSError):
                os.replace(backup, path)
        for folder in reversed(self.folders):
            with contextlib.suppress(OSError):  # not empty: it holds something else
                folder.rmdir()


def current_transaction() -> OutputTransaction | None:
    """The transaction of the running command, or None (library use: nothing recorded)."""
    return _CURRENT.get()


def record_output(path: str | os.PathLike[str]) -> None:
    """Announce a file about to be written by other means than ``atomic_open``."""
    tx = _CURRENT.get()
    if tx is not None:
        tx.will_write(path)


@contextlib.contextmanager
def outside_transaction():
    """Writes inside the block are kept whatever the command's end: training checkpoints,
    which ``train --resume`` continues from after a Ctrl-C."""
    token = _CURRENT.set(None)
    try:
        yield
    finally:
        _CURRENT.reset(token)


@contextlib.contextmanager
def output_transaction():
    """Open a transaction for the outputs written inside the block.

    The caller commits (:meth:`OutputTransaction.commit`) or rolls back
    (:meth:`OutputTransaction.rollback`) on the way out; an exception rolls
    back. Not committed when the block ends: rolled back.

    Examples
    --------
    >>> import os, tempfile
    >>> from xain_verify._io import atomic_write_text, output_transaction
    >>> d = tempfile.mkdtemp()
    >>> with output_transaction() as tx:
    ...     atomic_write_text(os.path.join(d, "out.txt"), "half a result")
    ...     tx.rollback()
    >>> os.listdir(d)
    []
    """
    tx = OutputTransaction()
    token = _CURRENT.set(tx)
    try:
        yield tx
    except BaseException:
        tx.rollback()
        raise
    else:
        tx.rollback()  # a no-op after commit()
    finally:
        _CURRENT.reset(token)
