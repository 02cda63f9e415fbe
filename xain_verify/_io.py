"""Small file helpers: atomic writes, output-path checks, terminal-safe text, hashing."""

from __future__ import annotations

import contextlib
import hashlib
import importlib.resources
import json
import math
import os
import re
import stat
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
    "check_input_file",
    "check_output_dir",
    "check_output_path",
    "file_sha256",
    "parse_json",
    "printable",
    "read_toml",
    "repo_data_dir",
    "resolve_data_file",
    "sha256_hex",
    "toml_position",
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
    # The write goes through a temporary file in the same folder: try one now,
    # so that an unwritable folder (/proc, read-only) fails before the work.
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise InputError(
            f"cannot write in the folder of {option} ({exc.strerror})",
            path=out,
            fix="choose a writable folder",
        ) from None
    os.close(fd)
    os.unlink(probe)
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


def check_output_dir(
    path: str | os.PathLike[str], *, option: str, create: bool = False, fix: str | None = None
) -> Path:
    """Refuse an output folder that exists as something else; with ``create``, make it.

    Called before any work, like :func:`check_output_path` for files.

    Raises
    ------
    InputError
        Naming the option (``--plot exists and is not a folder``).
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} exists and is not a folder", path=out, fix=fix)
    if create:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the folder ({exc.strerror})", path=out) from None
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


_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')


def _reject_constant(name: str):
    raise ValueError(f"{name} is not allowed")


def _unique_keys(pairs):
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        dup = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise ValueError(f"key {dup!r} appears twice")
    return out


def parse_json(data: bytes | str, *, max_depth: int | None = None):
    """Parse untrusted JSON: ``NaN``/``Infinity``, duplicate keys and deep nesting are refused.

    The nesting depth is measured on the bytes before parsing (brackets outside
    strings), so a file nested 200,000 deep costs one vectorised pass, not a
    recursion. The limit is :data:`xain_verify._limits.MAX_JSON_DEPTH` by default.

    Raises
    ------
    InputError
        With ``line:column`` for a syntax error.
    """
    import numpy as np

    from ._limits import MAX_JSON_DEPTH

    limit = MAX_JSON_DEPTH if max_depth is None else max_depth
    raw = data.encode("utf-8") if isinstance(data, str) else data
    bare = np.frombuffer(_JSON_STRING.sub(b'""', raw), dtype=np.uint8)
    step = np.isin(bare, (ord("["), ord("{"))).astype(np.int32) - np.isin(
        bare, (ord("]"), ord("}"))
    )
    if bare.size and int(np.cumsum(step).max()) > limit:
        raise InputError(f"JSON nested more than {limit} deep", fix="this is not a file we wrote")
    try:
        return json.loads(raw, parse_constant=_reject_constant, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"not valid JSON ({exc.msg})",
            where=f"{exc.lineno}:{exc.colno}",
            fix="the file may be truncated; regenerate it",
        ) from None
    except UnicodeDecodeError:
        raise InputError("not UTF-8 JSON") from None
    except ValueError as exc:  # NaN / Infinity literals, duplicate keys
        raise InputError(f"{exc} in JSON", fix="write plain JSON with finite numbers") from None
    except RecursionError:
        raise InputError(f"JSON nested more than {limit} deep") from None


def check_input_file(
    path: str | os.PathLike[str], *, kind: str, max_bytes: int | None = None
) -> int:
    """Refuse an input that is not a readable regular file (or is over ``max_bytes``); return its size.

    Devices, FIFOs and folders are refused before they are opened: reading
    ``/dev/zero`` or a pipe would never end.
    """
    path = Path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise InputError(f"cannot read {kind} file ({exc.strerror})", path=path) from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"the {kind} is not a regular file", path=path, fix="give a file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise InputError(
            f"file is {st.st_size / 2**20:.0f} MiB, over the {max_bytes // 2**20} MiB limit of a {kind} file",
            path=path,
        )
    return st.st_size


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


#: TOML data files larger than this are refused before they are read (shipped: < 20 kB).
MAX_TOML_BYTES = 4 * 2**20


def read_toml(path: str | os.PathLike[str], *, kind: str) -> tuple[dict, str]:
    """Parse a TOML file; return its tables and its text (for error positions).

    Raises
    ------
    InputError
        If the file cannot be read, is not UTF-8 or is not valid TOML (with
        the line and column tomllib reports).
    """
    check_input_file(path, kind=kind, max_bytes=MAX_TOML_BYTES)
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError(f"cannot read {kind} file ({exc.strerror})", path=path) from None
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
