"""Path checks before any work (outputs, untrusted inputs) and the shipped data folders."""

from __future__ import annotations

import importlib.resources
import os
import re
import tempfile
from pathlib import Path

from ..exceptions import InputError

__all__ = [
    "check_input_file",
    "check_output_dir",
    "check_output_path",
    "repo_data_dir",
    "resolve_data_file",
    "safe_filename",
]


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


def check_input_file(
    path: str | os.PathLike[str], *, kind: str, max_bytes: int | None = None
) -> int:
    """Refuse an input that is not a readable regular file (or is over ``max_bytes``); return its size.

    Devices, FIFOs and folders are refused before they are opened: reading
    ``/dev/zero`` or a pipe would never end.
    """
    from ._read import open_regular

    with open_regular(path, kind=kind, max_bytes=max_bytes) as fh:
        return os.fstat(fh.fileno()).st_size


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


def safe_filename(text: str) -> str:
    """``text`` as a file name: anything but letters, digits and ``_.-`` becomes ``_``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)
