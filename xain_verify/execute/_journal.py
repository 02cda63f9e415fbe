"""The journal: one JSON line per finished batch, so an interrupted run can resume.

The first line names the task and the run's identity (the fingerprints of its
shared values: the policies' and worlds' bytes); each later line is a
batch's key and its result as the task encodes it. Lines are appended and
flushed as batches finish. A journal is read back as any untrusted file:
a regular file within :data:`~xain_verify._limits.MAX_JOURNAL_BYTES`, JSON read
by the project's reader, every key checked against the batches planned; a
last line cut short by the interruption is dropped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .._io import parse_json, read_input
from .._limits import MAX_JOURNAL_BYTES
from ..exceptions import InputError

__all__ = ["FORMAT", "Journal"]

FORMAT = "xain-batches"
FORMAT_VERSION = 1


class Journal:
    """Append finished batches to ``path``; :meth:`read` the ones already there."""

    def __init__(self, path: str | os.PathLike[str], *, task: str, run: str) -> None:
        self.path = Path(path)
        self.head = {"format": FORMAT, "format_version": FORMAT_VERSION, "task": task, "run": run}
        self._file = None

    def read(self, keys: set[str], decode) -> dict:
        """``{key: result}`` of the batches the journal holds (none if it does not exist)."""
        if not self.path.exists():
            return {}
        raw = read_input(self.path, kind="journal", max_bytes=MAX_JOURNAL_BYTES)
        lines = raw.split(b"\n")
        if lines and lines[-1] == b"":
            lines.pop()
        elif lines:
            lines.pop()  # cut short by an interruption: that batch runs again
        if not lines:
            return {}
        head = self._line(lines[0], 1)
        if head != self.head:
            raise InputError(
                "the journal was written by another run (other task, policies, worlds or options)",
                path=self.path,
                fix="rerun without --resume to start afresh, or with the same command",
            )
        out = {}
        for n, line in enumerate(lines[1:], start=2):
            rec = self._line(line, n)
            if not (isinstance(rec, dict) and set(rec) == {"key", "result"}):
                raise InputError("expected {key, result}", path=self.path, where=f"line {n}")
            if rec["key"] not in keys:
                raise InputError(
                    "a batch this run does not plan", path=self.path, where=f"line {n}"
                )
            try:
                out[rec["key"]] = decode(rec["result"])
            except (TypeError, ValueError, KeyError, IndexError) as exc:
                raise InputError(
                    f"malformed result ({str(exc)[:100]})", path=self.path, where=f"line {n}"
                ) from None
        return out

    def _line(self, line: bytes, n: int):
        try:
            return parse_json(line)
        except InputError as exc:
            raise InputError(exc.problem, path=self.path, where=f"line {n}", fix=exc.fix) from None

    def start(self, *, keep: bool) -> None:
        """Start appending: after the batches already there (``keep``), or afresh."""
        if keep and self.path.exists():
            raw = read_input(self.path, kind="journal", max_bytes=MAX_JOURNAL_BYTES)
            if raw and not raw.endswith(b"\n"):  # drop the cut-short last line
                self.path.write_bytes(raw[: raw.rfind(b"\n") + 1])
        if not (keep and self.path.exists() and self.path.stat().st_size):
            self.path.write_text(json.dumps(self.head) + "\n")
        self._file = self.path.open("a", encoding="utf-8")

    def append(self, key: str, result) -> None:
        self._file.write(json.dumps({"key": key, "result": result}) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
