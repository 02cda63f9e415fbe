"""The project configuration: ``xain-verify.toml`` or ``[tool.xain-verify]`` in ``pyproject.toml``.

Found the way ruff and pytest find theirs: from the current folder upwards,
the first folder that holds ``xain-verify.toml`` (any content) or a
``pyproject.toml`` with a ``[tool.xain-verify]`` table; in one folder
``xain-verify.toml`` wins. That folder is the config *root*: every path in
the file is relative to it. A config file is untrusted input like any other:
a regular file, size-capped, every key checked (an unknown key is an error,
so a typo never passes as a default), one located line on error.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from .._io import TableReader, check_input_file, read_toml
from .._limits import MAX_CONFIG_ENTRIES
from ..exceptions import InputError

__all__ = [
    "REPORT_FORMATS",
    "ProjectConfig",
    "TreeGlob",
    "find_config",
    "is_tree_file",
    "load_config",
]

CONFIG_FILE = "xain-verify.toml"
PYPROJECT = "pyproject.toml"
TOOL_TABLE = "tool.xain-verify"
#: The report formats a config may ask ``check`` to write (besides the terminal's text).
REPORT_FORMATS = ("text", "json", "junit", "sarif", "html")
_KEYS = {"specs", "parameters", "trees", "reports"}
_TREE_KEYS = {"glob", "schema"}


@dataclass(frozen=True)
class TreeGlob:
    """``[[trees]]``: files matching ``glob`` (relative to the root, ``**`` allowed) are
    tree files over ``schema`` (a shipped name, a schema file under the root, or None:
    the schema the tree file names)."""

    glob: str
    schema: str | None = None


@dataclass(frozen=True)
class ProjectConfig:
    """A loaded project configuration (empty when there is none).

    Attributes
    ----------
    path : Path or None
        The file read (None: no configuration).
    root : Path
        The folder paths are relative to (the file's folder; else the current folder).
    specs : tuple of Path
        Spec files: each listed file, and every ``*.toml`` of each listed folder
        (sorted), in order, without repeats.
    parameters : dict
        ``{"SPEC.NAME": value}`` overrides, as ``--param`` gives them.
    trees : tuple of TreeGlob
    reports : dict
        ``{format: Path}``: reports ``check`` writes besides its terminal output.
    """

    path: Path | None = None
    root: Path = field(default_factory=Path.cwd)
    specs: tuple = ()
    parameters: dict = field(default_factory=dict)
    trees: tuple = ()
    reports: dict = field(default_factory=dict)
    #: ``{"SPEC.NAME": "LINE:COL: KEY"}``: where each parameter is written, for messages.
    parameter_places: dict = field(default_factory=dict, repr=False)

    @property
    def where(self) -> str:
        """How messages name this configuration."""
        return "no configuration" if self.path is None else str(self.path)

    def tree_files(self) -> list[Path]:
        """Every file the ``trees`` globs match under the root, sorted, without repeats."""
        found: dict[Path, None] = {}
        for g in self.trees:
            for p in sorted(self.root.glob(g.glob)):
                if p.is_file():
                    found.setdefault(_shown(p), None)
        return list(found)

    def tree_glob(self, path: str | os.PathLike[str]) -> TreeGlob | None:
        """The first ``[[trees]]`` entry that matches ``path`` (an existing file), or None."""
        try:
            target = Path(path).resolve()
        except OSError:
            return None
        for g in self.trees:
            if any(p.resolve() == target for p in self.root.glob(g.glob)):
                return g
        return None

    def schema_for(self, path) -> str | None:
        """The schema ``--schema`` would give for ``path``: its glob's, as a root-relative
        file when it names one."""
        g = self.tree_glob(path)
        if g is None or g.schema is None:
            return None
        return str(self.root / g.schema) if Path(g.schema).suffix else g.schema

    def relative(self, path: str | os.PathLike[str]) -> str:
        """``path`` relative to the root when it lies under it (POSIX form), else absolute."""
        p = Path(path).resolve()
        try:
            return p.relative_to(self.root.resolve()).as_posix()
        except ValueError:
            return str(p)


def _shown(p: Path) -> Path:
    """``p`` relative to the current folder when it lies under it (how reports name it)."""
    try:
        return p.relative_to(Path.cwd())
    except ValueError:
        return p


def find_config(start: str | os.PathLike[str] | None = None) -> Path | None:
    """The configuration file for ``start`` (default: the current folder), or None.

    From ``start`` upwards, the first folder with ``xain-verify.toml``, or with a
    ``pyproject.toml`` that has a ``[tool.xain-verify]`` table (read with the size
    cap; one without the table is passed over, as pytest and ruff do).
    """
    here = Path(start if start is not None else Path.cwd()).resolve()
    for folder in (here, *here.parents):
        own = folder / CONFIG_FILE
        if own.exists():
            return own
        py = folder / PYPROJECT
        if py.is_file():
            data, _ = read_toml(py, kind="pyproject.toml")
            if isinstance(data.get("tool"), dict) and "xain-verify" in data["tool"]:
                return py
    return None


def load_config(path: str | os.PathLike[str] | None) -> ProjectConfig:
    """Read and check a configuration file (None: the empty configuration).

    Raises
    ------
    InputError
        A file that is not a regular file, too large, not TOML, or with a key
        that is unknown, of the wrong type, or naming a spec file, folder or
        schema file that does not exist; the message names the file, the line
        and the key.
    """
    if path is None:
        return ProjectConfig()
    path = Path(path)
    check_input_file(path, kind="configuration")
    data, text = read_toml(path, kind="configuration")
    pyproject = path.name == PYPROJECT
    if pyproject:
        table = (data.get("tool") or {}).get("xain-verify")
        prefix = TOOL_TABLE
        if table is None:
            raise InputError(
                f"no [{TOOL_TABLE}] table", path=path, fix=f"add one, or use {CONFIG_FILE}"
            )
    else:
        table, prefix = data, ""
    r = TableReader(path, data, text=text)
    root = path.resolve().parent

    def at(key: str) -> str:
        return f"{prefix}.{key}" if prefix else key

    def err(key: str, problem: str, fix: str | None = None) -> InputError:
        return r.error(at(key) if key else prefix, problem, fix)

    if not isinstance(table, dict):
        raise err("", "expected a table")
    for key in table:
        if key not in _KEYS:
            raise err(key, "unknown key", fix=f"use one of {', '.join(sorted(_KEYS))}")
    specs = _specs(table.get("specs", []), root, err)
    params = table.get("parameters", {})
    if not isinstance(params, dict):
        raise err("parameters", "expected a table of SPEC.NAME = VALUE")
    if len(params) > MAX_CONFIG_ENTRIES:
        raise err("parameters", f"more than {MAX_CONFIG_ENTRIES} entries")
    for key in params:
        spec, dot, name = key.partition(".")
        if not (spec and dot and name):
            raise err(f'parameters."{key}"', "a parameter is named SPEC.NAME", fix='"freezing.m_A"')
    trees = _trees(table.get("trees", []), root, err)
    reports = _reports(table.get("reports", {}), root, err)
    places = {k: err(f'parameters."{k}"', "").where for k in params}
    return ProjectConfig(
        path=path,
        root=root,
        specs=specs,
        parameters=dict(params),
        trees=trees,
        reports=reports,
        parameter_places=places,
    )


def is_tree_file(path: str | os.PathLike[str]) -> bool:
    """True for a file whose content says it is a tree: a ``.json`` file with
    ``"format": "xain-tree"`` (or one that names the format but does not parse: a broken
    tree is a tree, so that checking it fails loudly instead of skipping it)."""
    from .._io import parse_json, read_input
    from .._limits import MAX_TREE_BYTES

    p = Path(path)
    if p.suffix.lower() != ".json":
        return False
    try:
        data = read_input(p, kind="tree", max_bytes=MAX_TREE_BYTES)
    except (InputError, OSError):
        return p.exists()  # unreadable, a FIFO, too large: let the tree loader say why
    if b'"xain-tree"' not in data:
        return False
    try:
        doc = parse_json(data)
    except InputError:
        return True
    return isinstance(doc, dict) and doc.get("format") == "xain-tree"


def _specs(items, root: Path, err) -> tuple:
    if not isinstance(items, list) or not all(isinstance(s, str) for s in items):
        raise err("specs", "expected an array of spec files and folders (strings)")
    if len(items) > MAX_CONFIG_ENTRIES:
        raise err("specs", f"more than {MAX_CONFIG_ENTRIES} entries")
    out: dict[Path, None] = {}
    for i, s in enumerate(items):
        p = root / s
        if p.is_dir():
            found = sorted(p.glob("*.toml"))
            if not found:
                raise err(f"specs[{i}]", f"folder {s} holds no .toml spec file")
            for f in found:
                out.setdefault(f, None)
        elif p.is_file():
            out.setdefault(p, None)
        else:
            raise err(
                f"specs[{i}]",
                f"spec file or folder {s} not found under {root}",
                fix="paths are relative to the configuration's folder",
            )
    return tuple(out)


def _trees(items, root: Path, err) -> tuple:
    if not isinstance(items, list):
        raise err("trees", "expected an array of tables: [[trees]] glob = ..., schema = ...")
    if len(items) > MAX_CONFIG_ENTRIES:
        raise err("trees", f"more than {MAX_CONFIG_ENTRIES} entries")
    out = []
    for i, t in enumerate(items):
        w = f"trees[{i}]"
        if not isinstance(t, dict):
            raise err(w, "expected a table with glob and schema")
        for key in t:
            if key not in _TREE_KEYS:
                raise err(f"{w}.{key}", "unknown key", fix="use glob, schema")
        glob = t.get("glob")
        if not isinstance(glob, str) or not glob.strip():
            raise err(f"{w}.glob", "expected a non-empty glob string", fix='"policies/**/*.json"')
        if Path(glob).is_absolute() or ".." in Path(glob).parts:
            raise err(f"{w}.glob", "a glob is relative to the configuration's folder")
        schema = t.get("schema")
        if schema is not None and not isinstance(schema, str):
            raise err(f"{w}.schema", "expected a schema name or a schema file")
        if schema is not None and Path(schema).suffix and not (root / schema).is_file():
            raise err(f"{w}.schema", f"schema file {schema} not found under {root}")
        out.append(TreeGlob(glob=glob, schema=schema))
    return tuple(out)


def _reports(table, root: Path, err) -> dict:
    if not isinstance(table, dict):
        raise err("reports", "expected a table of FORMAT = FILE")
    out = {}
    for fmt, file in table.items():
        if fmt not in REPORT_FORMATS:
            raise err(f"reports.{fmt}", "unknown format", fix=f"use {', '.join(REPORT_FORMATS)}")
        if not isinstance(file, str) or not file.strip():
            raise err(f"reports.{fmt}", "expected a file name")
        out[fmt] = root / file
    return out
