"""Path checks before any work (outputs, untrusted inputs) and the shipped data folders."""

from __future__ import annotations

import importlib.resources
import os
import re
import tempfile
from pathlib import Path

from ..exceptions import InputError
from ._outputs import current_transaction

__all__ = [
    "check_input_file",
    "check_output_dir",
    "check_output_path",
    "document_roots",
    "named_file",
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

    Called before any work, like :func:`check_output_path` for files. A folder
    it creates belongs to the command's output transaction (removed if the
    command fails, see :mod:`._outputs`).

    Raises
    ------
    InputError
        Naming the option (``--plot exists and is not a folder``).
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} exists and is not a folder", path=out, fix=fix)
    if create:
        missing = []
        p = Path(os.path.abspath(out))
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(
                f"{option}: cannot create the folder ({exc.strerror})", path=out
            ) from None
        tx = current_transaction()
        if tx is not None:  # removed again if the command fails
            tx.made_folders(reversed(missing))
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


def _shipped_roots() -> tuple[Path, ...]:
    """The installed package and its shipped data folders (in a checkout: ``specs/`` etc.)."""
    package = Path(str(importlib.resources.files("xain_verify")))
    return (package, repo_data_dir("specs"), repo_data_dir("sim", "scenarios"))


def document_roots(document: str | os.PathLike[str], root=None) -> tuple[Path, ...]:
    """Where the files a report or certificate names may be opened.

    ``root`` (the ``--root`` option; a path or a sequence of paths) when given,
    else the document's own folder; the installed package and its shipped data
    are always allowed.
    """
    if root is None:
        chosen = [Path(document).resolve().parent]
    elif isinstance(root, (str, os.PathLike)):
        chosen = [Path(root).resolve()]
    else:
        chosen = [Path(r).resolve() for r in root]
    return (*chosen, *(r.resolve() for r in _shipped_roots()))


def named_file(
    name: str | os.PathLike[str],
    *,
    roots,
    kind: str,
    document: str | os.PathLike[str] | None = None,
    where: str | None = None,
) -> Path:
    """The file ``name`` that a report or certificate names, refused unless it lies under
    one of ``roots`` (see :func:`document_roots`).

    A document is untrusted, and the files it names are opened on its word: a
    certificate naming ``/etc/shadow`` or ``../../secret.toml`` must not make a
    command read it. The check is on the real path (symlinks followed), so a
    link inside a root that points outside is refused too. A relative name is
    taken from the current folder, as the commands that wrote it did.

    Raises
    ------
    InputError
        Naming the document and the place, with the fix (``--root``).
    """
    real = Path(name).resolve()
    for r in roots:
        if real == r or real.is_relative_to(r):
            return Path(name)
    raise InputError(
        f"the {kind} {os.fspath(name)!r} it names is outside the folders it may name",
        path=document,
        where=where,
        fix="pass --root FOLDER (the folder that holds it) if you trust this file",
    )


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
