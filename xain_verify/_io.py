"""Small file helpers: atomic writes, output-path checks, terminal-safe text, hashing."""

from __future__ import annotations

import contextlib
import hashlib
import importlib.resources
import json
import os
import re
import tempfile
import tomllib
from pathlib import Path

from .exceptions import InputError

__all__ = [
    "TableReader",
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "canonical_json",
    "check_output_path",
    "file_sha256",
    "printable",
    "read_toml",
    "repo_data_dir",
    "resolve_data_file",
    "sha256_hex",
]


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
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_output_path(
    path: str | os.PathLike[str],
    *,
    inputs=(),
    option: str = "-o",
) -> Path:
    """Refuse an output path before any work is done; return it as a :class:`Path`.

    Refused: an empty path, an existing directory or non-regular file, a
    missing parent folder, and any path that is one of ``inputs`` (the same
    file, through another name, a symlink or a hard link).

    Raises
    ------
    InputError
        Naming the option and the fix.
    """
    text = os.fspath(path)
    if not text:
        raise InputError(f"{option} is an empty path", fix="give a file name")
    out = Path(text)
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        raise InputError(
            f"the folder of {option} does not exist",
            path=out,
            fix=f"create {directory} first or choose another output path",
        )
    if out.exists() and not out.is_file():
        raise InputError(
            f"{option} exists and is not a regular file", path=out, fix="give a file name"
        )
    for src in inputs:
        src = Path(src)
        same = out.resolve() == src.resolve()
        if not same and out.exists() and src.exists():
            same = os.path.samefile(out, src)
        if same:
            raise InputError(
                f"{option} would overwrite the input {src}",
                path=out,
                fix="choose another output path",
            )
    return out


def printable(text: object) -> str:
    """``text`` with every non-printable character escaped, for terminal output.

    Strings from files (names, provenance) go through this before they are
    printed, so that a crafted file cannot move the cursor, recolour the
    screen or print a fake verdict: ``"a\x1b[2Jb"`` prints as ``a\\x1b[2Jb``.
    """
    text = str(text)
    if text.isprintable():
        return text
    return "".join(
        c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text
    )


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


def canonical_json(obj) -> bytes:
    """JSON with sorted keys and no whitespace: the bytes that hashes are taken over."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def sha256_hex(data: bytes) -> str:
    """``"sha256:"`` followed by the hex digest of ``data``."""
    return "sha256:" + hashlib.sha256(data).hexdigest()


def file_sha256(path: str | os.PathLike[str]) -> str:
    """``"sha256:"`` hash of a file's bytes, read in blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return "sha256:" + h.hexdigest()


def repo_data_dir(*parts: str) -> Path:
    """A shipped data folder (``specs``, ``sim/scenarios``, ...).

    The folders live once, at the top of the repository. An installed wheel
    carries them as ``xain_verify/_data/`` (the build backend maps them there,
    see ``pyproject.toml``); a checkout or an editable install reads them in
    place. Found through :mod:`importlib.resources`; a package imported from
    a zip file is not supported (the folders are globbed).
    """
    package = Path(str(importlib.resources.files("xain_verify")))
    packaged = package / "_data"
    root = packaged if packaged.is_dir() else package.parent
    return root.joinpath(*parts)


def resolve_data_file(name_or_path: str | os.PathLike[str], *, folder: Path, kind: str) -> Path:
    """The file a name or path stands for.

    A bare name (no suffix, no folder) names the shipped file
    ``folder/NAME.toml``; anything else is a path.

    Raises
    ------
    InputError
        For a bare name with no shipped file, listing the shipped names.
    """
    text = os.fspath(name_or_path)
    path = Path(text)
    if path.suffix or os.sep in text or "/" in text:
        return path
    shipped = folder / f"{text}.toml"
    if not shipped.is_file():
        names = ", ".join(sorted(p.stem for p in folder.glob("*.toml")))
        raise InputError(
            f"unknown {kind} {text!r}", fix=f"use one of {names} or the path of a .toml file"
        )
    return shipped


def read_toml(path: str | os.PathLike[str], *, kind: str) -> tuple[dict, str]:
    """Parse a TOML file; return its tables and its text (for error positions).

    Raises
    ------
    InputError
        If the file cannot be read, is not UTF-8 or is not valid TOML (with
        the line and column tomllib reports).
    """
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError(f"cannot read {kind} file ({exc.strerror})", path=path) from None
    except UnicodeDecodeError:
        raise InputError(f"{kind} file is not UTF-8", path=path) from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        where = f"{m.group(1)}:{m.group(2)}" if m else None
        raise InputError(f"not valid TOML ({exc})", path=path, where=where) from None


class TableReader:
    """Reads the tables of one parsed TOML file, key by key.

    Every problem is an :class:`InputError` naming the file and the dotted key
    (``features[3].kind``); unknown keys are refused, so a typo never passes
    silently as a default.
    """

    def __init__(self, path: str | os.PathLike[str], data: dict) -> None:
        self.path = Path(path)
        self.data = data

    def error(self, where: str, problem: str, fix: str | None = None) -> InputError:
        return InputError(problem, path=self.path, where=where or None, fix=fix)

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
        """``t[key]``, checked to be of ``kind`` (bools are not numbers); ``default`` if absent."""
        if key not in t:
            if default is ...:
                raise self.error(where, f"missing key {key!r}")
            return default
        value = t[key]
        numeric = kind in (int, float, (int, float))
        if not isinstance(value, kind) or (numeric and isinstance(value, bool)):
            raise self.error(f"{where}.{key}" if where else key, f"expected {_KIND_NAMES[kind]}")
        return value


_KIND_NAMES = {
    (int, float): "a number",
    float: "a number",
    str: "a string",
    int: "an integer",
    list: "an array",
    dict: "a table",
}
