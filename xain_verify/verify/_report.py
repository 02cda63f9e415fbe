"""The verification results (what ``check`` found, per tree and spec) and their JSON.

The data classes are the model; the JSON report (format ``xain-check-report``,
documented in ``specs/README.md``) is its serialisation, written streaming and
read back checked. Version 2 stores a witness compactly: the non-grid
features as numbers and, per grid frame, the list of occupied cells. Version 1
(a full list of numbers per witness, plus the path and a name-to-value view)
is still read by :func:`load_report` / :meth:`Report.from_dict`.
:mod:`._report_formats` renders a report as text, JUnit XML and SARIF.
"""

from __future__ import annotations

import json
import os
import platform
from dataclasses import dataclass, field, fields

import numpy as np

from .._io import atomic_open, read_json
from .._limits import MAX_REPORT_BYTES
from ..exceptions import ExitCode, InputError

__all__ = [
    "REPORT_FORMAT",
    "REPORT_VERSION",
    "Report",
    "SpecResult",
    "TreeError",
    "TreeReport",
    "Undecided",
    "Violation",
    "load_report",
    "load_trees",
    "to_json",
    "write_json",
]

REPORT_FORMAT = "xain-check-report"
#: Version 2: compact witnesses, feature names and grid layout per tree, no paths.
REPORT_VERSION = 2


def _tree_identity(t) -> dict:
    """The fields that identify a checked tree, in JSON reports and certificates alike."""
    return {
        "path": t.path,
        "content_hash": t.content_hash,
        "schema": t.schema,
        "schema_hash": t.schema_hash,
        "nodes": t.nodes,
        "leaves": t.leaves,
    }


def combined_verdict(verdicts) -> str:
    """``violated`` if any part is, else ``undecided``, else ``vacuous``, else ``certified``."""
    verdicts = set(verdicts)
    for v in ("violated", "undecided", "vacuous"):
        if v in verdicts:
            return v
    return "certified"


@dataclass(frozen=True)
class Violation:
    """A violating leaf with a replayed witness state.

    Attributes
    ----------
    leaf : int
        Node id of the leaf.
    action : str
        The leaf's (forbidden) action.
    witness : ndarray of shape (n_features,), float32
        A full state (every feature) that reaches the leaf and satisfies the
        condition; ``tree.predict(witness[None])`` gives ``action``.
    found_by : {"intervals", "intervals+z3", "z3"}
    path : list of str or None
        The conditions from the root to the leaf as stored in a version-1
        report; None otherwise (see :meth:`TreeReport.leaf_path`).
    """

    leaf: int
    action: str
    witness: np.ndarray = field(repr=False, compare=False)
    found_by: str
    path: list | None = None


@dataclass(frozen=True)
class Undecided:
    """A leaf whose query got no answer (timeout, unknown, no float32 witness)."""

    leaf: int
    action: str
    reason: str
    path: list | None = None


@dataclass(frozen=True)
class SpecResult:
    """The outcome of one spec on one tree, with the query counts.

    Every leaf's query is answered by exactly one of: ``unreachable`` (its box
    misses the domain), ``allowed`` (its action is not forbidden),
    ``inherited`` (known UNSAT from an earlier check: its box lies inside a
    leaf proven for this spec with the same action; only repair's re-checks
    have these), ``by_intervals`` and ``z3_queries`` (in solver-only mode
    every other leaf is a z3 query and the first two counts are informational).

    ``non_vacuous`` is True when the condition was shown satisfiable over the
    schema's domain with a non-empty forbidden set (a spec that could be
    violated at all), False when it was shown vacuous, None when that check
    was undecided or not recorded (a version-1 report). ``verdict`` is about
    violations only; :attr:`outcome` is the verdict that counts, where a
    vacuous spec is ``"vacuous"``, never ``"certified"``.
    """

    name: str
    path: str
    file_hash: str
    source: str
    parameters: dict
    leaves: int
    unreachable: int
    allowed: int
    by_intervals: int
    z3_queries: int
    violations: list = field(default_factory=list)
    undecided: list = field(default_factory=list)
    time_s: float = 0.0
    solver_only: bool = False
    stopped_at_first: bool = False
    non_vacuous: bool | None = None
    #: Leaves known UNSAT from an earlier check and not queried again (repair's re-check).
    inherited: int = 0

    @property
    def verdict(self) -> str:
        if self.violations:
            return "violated"
        if self.undecided:
            return "undecided"
        return "certified"

    @property
    def outcome(self) -> str:
        """``verdict``, except that a vacuous spec with no violation is ``"vacuous"``."""
        v = self.verdict
        return "vacuous" if v == "certified" and self.non_vacuous is False else v

    @property
    def violating_leaves(self) -> list[int]:
        return [v.leaf for v in self.violations]


@dataclass(frozen=True)
class TreeReport:
    """All spec results for one tree.

    ``tree`` is the checked :class:`~xain_verify.TreePolicy` (None for a
    report read back from JSON); it is not part of the JSON.
    """

    path: str | None
    content_hash: str
    schema: str
    schema_hash: str
    nodes: int
    leaves: int
    prepare_time_s: float
    results: list
    #: (offset, frames, rows, cols) of the schema's grid, for drawing witnesses; or None.
    grid: tuple | None = None
    feature_names: tuple = ()
    tree: object = field(default=None, repr=False, compare=False)
    #: Shipped specs for the schema that this check left out (``--only-spec``): said in
    #: every report and certificate, so a replaced set is never silent.
    not_checked: tuple = ()

    @property
    def verdict(self) -> str:
        return combined_verdict(r.outcome for r in self.results)

    @property
    def time_s(self) -> float:
        return self.prepare_time_s + sum(r.time_s for r in self.results)

    def leaf_path(self, v) -> list[str] | None:
        """The conditions from the root to a violation's (or undecided) leaf, in feature names.

        From the tree when the report holds it, else as stored in a version-1
        report, else None (``TreePolicy.describe_path(leaf)`` gives it).
        """
        if self.tree is not None:
            return self.tree.describe_path(v.leaf)
        return v.path

    def validate_for(self, tree, *, path=None, where: str = "") -> None:
        """Refuse these results for ``tree`` unless they fit it: the layout, every leaf id
        and every witness's route (each witness is replayed through ``tree``).

        A report read from a file is untrusted: its content hash says which tree
        it claims to be about, this checks that what it says holds for that tree
        before any of it is used (a leaf 17 whose witness routes to leaf 18 is
        refused, as are leaf ids that are internal nodes, negative or huge).

        Raises
        ------
        InputError
            Naming ``path`` and the dotted place (``trees[0].specs[1].violations[3].leaf``).
        """

        def bad(place: str, problem: str) -> InputError:
            at = f"{where}.{place}" if where and place else where or place or None
            return InputError(
                problem, path=path, where=at, fix="regenerate the report with check on this tree"
            )

        schema = tree.schema
        if (self.schema, self.schema_hash) != (schema.name, schema.hash):
            raise bad("schema", f"made for schema {self.schema!r}, the tree's is {schema.name!r}")
        names = tuple(schema.feature_names)
        if self.feature_names and tuple(self.feature_names) != names:
            raise bad(
                "feature_names",
                f"{len(self.feature_names)} features that are not the tree's {len(names)}",
            )
        if (self.nodes, self.leaves) != (tree.node_count, tree.n_leaves):
            raise bad(
                "nodes",
                f"{self.nodes} nodes and {self.leaves} leaves, the tree has "
                f"{tree.node_count} and {tree.n_leaves}",
            )
        is_leaf = tree.is_leaf
        action_names = schema.action_names

        def leaf_of(leaf, place: str) -> int:
            if not 0 <= leaf < tree.node_count or not is_leaf[leaf]:
                kind = "an internal node" if 0 <= leaf < tree.node_count else "not a node"
                raise bad(place, f"leaf id {str(leaf)[:40]} is {kind} of the tree")
            return leaf

        for j, r in enumerate(self.results):
            for k, v in enumerate(r.violations):
                at = f"specs[{j}].violations[{k}]"
                leaf = leaf_of(v.leaf, f"{at}.leaf")
                w = np.asarray(v.witness)
                if w.shape != (len(names),) or not np.isfinite(w).all():
                    raise bad(f"{at}.witness", f"not a finite state of {len(names)} features")
                reached = int(tree.apply(w[None])[0])
                if reached != leaf:
                    raise bad(f"{at}.witness", f"routes to leaf {reached}, not to leaf {leaf}")
                if v.action != action_names[tree.action[leaf]]:
                    raise bad(
                        f"{at}.action",
                        f"{v.action!r}, but leaf {leaf} picks {action_names[tree.action[leaf]]!r}",
                    )
            for k, u in enumerate(r.undecided):
                leaf_of(u.leaf, f"specs[{j}].undecided[{k}].leaf")

    def nonzero(self, witness) -> dict:
        """The compact view of a witness: the non-grid features and the grid cells that are 1."""
        names = self.feature_names or tuple(f"x[{i}]" for i in range(len(witness)))
        w = np.asarray(witness)
        grid = _grid_mask(len(w), self.grid)
        keep = np.flatnonzero(~grid | (w != 0))
        return {names[i]: _num(v) for i, v in zip(keep.tolist(), w[keep].tolist(), strict=True)}


@dataclass(frozen=True)
class TreeError:
    """A tree that could not be checked: bad input (it does not load), with the one-line error.

    A report of several trees keeps every other tree's results beside it
    (JUnit ``<error>``, a SARIF tool notification), and its exit code is 2.
    """

    path: str
    message: str


def load_trees(paths, *, schema=None) -> tuple[list, list, list]:
    """Load the trees of one check, keeping going past the ones that are bad input.

    ``schema``: a schema (name, path or object) for every tree, or a function of a
    tree's path giving its schema (a project's configured globs).

    Returns
    -------
    trees : list of TreePolicy
    paths : list of str
        The paths of ``trees``.
    errors : list of TreeError
        One per file that does not load, with its one-line message.
    """
    from ..model import TreePolicy

    trees, good, errors = [], [], []
    for p in paths:
        try:
            trees.append(TreePolicy.load(p, schema=schema(p) if callable(schema) else schema))
            good.append(os.fspath(p))
        except InputError as exc:
            errors.append(TreeError(os.fspath(p), str(exc.located(path=p))))
    return trees, good, errors


@dataclass(frozen=True)
class Report:
    """The outcome of ``check``: one :class:`TreeReport` per tree, and a
    :class:`TreeError` per tree that could not be checked."""

    trees: list
    time_s: float = 0.0
    errors: list = field(default_factory=list)

    @property
    def verdict(self) -> str:
        """``error`` if a tree could not be checked, else the trees' combined verdict."""
        return "error" if self.errors else combined_verdict(t.verdict for t in self.trees)

    @property
    def exit_code(self) -> ExitCode:
        """2 if a tree could not be checked, else 1 if anything is violated, else 3 if
        anything is undecided, else 2 if a spec is vacuous, else 0."""
        return {
            "error": ExitCode.BAD_INPUT,
            "violated": ExitCode.VIOLATED,
            "undecided": ExitCode.UNDECIDED,
            "vacuous": ExitCode.BAD_INPUT,
            "certified": ExitCode.OK,
        }[self.verdict]

    def with_errors(self, errors) -> Report:
        """This report with ``errors`` (:class:`TreeError`) added."""
        return Report(trees=self.trees, time_s=self.time_s, errors=[*self.errors, *errors])

    def to_dict(self) -> dict:
        """The JSON document (format version :data:`REPORT_VERSION`) as Python objects."""
        return json.loads(to_json(self))

    @classmethod
    def from_dict(cls, doc, *, path=None) -> Report:
        """Read a JSON report document (format version 1 or 2) back into a :class:`Report`.

        Raises
        ------
        InputError
            For anything that is not a report of a known version, naming the
            place (``trees[0].specs[1].violations[3].witness``).
        """
        return _Reader(path).report(doc)


# ----------------------------------------------------------------------------- witnesses


def _num(v):
    f = float(v)
    return int(f) if f.is_integer() and abs(f) < 2**53 else f


def _grid_mask(n: int, grid) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    if grid is not None:
        offset, frames, rows, cols = grid
        mask[offset : offset + len(frames) * rows * cols] = True
    return mask


def _grid_tuple(schema) -> tuple | None:
    g = schema.grid
    return None if g is None else (g.offset, tuple(g.frames), g.rows, g.cols)


def versions() -> dict:
    import numpy
    import z3

    from .._version import __version__

    return {
        "xain_verify": __version__,
        "z3": z3.get_version_string(),
        "numpy": numpy.__version__,
        "python": platform.python_version(),
    }


def _encode_witnesses(W: np.ndarray, grid) -> list[str]:
    """JSON text of each witness row: ``{"features": [...], "grid": [[cells], ...]}``.

    Vectorised over the rows; numbers are the float32 values written exactly
    (as float64 shortest repr), integral values without a fraction.
    """
    n, nf = W.shape
    mask = _grid_mask(nf, grid)
    feats = W[:, ~mask].astype(np.float64)
    integral = (feats == np.round(feats)) & (np.abs(feats) < 2**53)
    rows = []
    for vals, ints in zip(feats.tolist(), integral.tolist(), strict=True):
        rows.append(
            ",".join(str(int(v)) if i else repr(v) for v, i in zip(vals, ints, strict=True))
        )
    if grid is None:
        return [f'{{"features":[{r}]}}' for r in rows]
    offset, frames, n_rows, n_cols = grid
    per = n_rows * n_cols
    G = W[:, offset : offset + len(frames) * per].reshape(n, len(frames), per) != 0
    counts = G.sum(2).ravel()
    cells = np.nonzero(G)[2].tolist()
    out, start, k = [], 0, 0
    for r in rows:
        parts = []
        for _ in frames:
            c = int(counts[k])
            parts.append("[" + ",".join(map(str, cells[start : start + c])) + "]")
            start += c
            k += 1
        out.append(f'{{"features":[{r}],"grid":[{",".join(parts)}]}}')
    return out


# ----------------------------------------------------------------------------- JSON out


def _dumps(obj) -> str:
    return json.dumps(obj, allow_nan=False, ensure_ascii=False)


def _open_object(d: dict, last_key: str) -> str:
    """``d`` as one JSON line, left open after ``"last_key": [``."""
    head = _dumps(d)[:-1]
    return f'{head}{", " if d else ""}"{last_key}": ['


def _json_chunks(report: Report):
    """The JSON report as a stream of text chunks (one line per witness; no per-number lines)."""
    top = {
        "format": REPORT_FORMAT,
        "format_version": REPORT_VERSION,
        "verdict": report.verdict,
        "exit_code": int(report.exit_code),
        "time_s": report.time_s,
        "versions": versions(),
    }
    yield _open_object(top, "trees") + "\n"
    for ti, t in enumerate(report.trees):
        head = {
            **_tree_identity(t),
            "verdict": t.verdict,
            "shipped_not_checked": list(t.not_checked),
            "prepare_time_s": t.prepare_time_s,
            "feature_names": list(t.feature_names),
            "grid": None
            if t.grid is None
            else dict(zip(("offset", "frames", "rows", "cols"), t.grid, strict=True)),
        }
        yield " " + _open_object(head, "specs") + "\n"
        for si, r in enumerate(t.results):
            d = {
                f.name: getattr(r, f.name)
                for f in fields(r)
                if f.name not in ("violations", "undecided")
            }
            d["verdict"] = r.outcome
            yield "  " + _open_object(d, "violations") + "\n"
            vs = r.violations
            if vs:
                enc = _encode_witnesses(np.stack([v.witness for v in vs]), t.grid)
                for k, (v, w) in enumerate(zip(vs, enc, strict=True)):
                    sep = "," if k + 1 < len(vs) else ""
                    yield (
                        f'   {{"leaf": {int(v.leaf)}, "action": {_dumps(v.action)}, '
                        f'"found_by": {_dumps(v.found_by)}, "witness": {w}}}{sep}\n'
                    )
            yield '  ], "undecided": [\n'
            for k, u in enumerate(r.undecided):
                sep = "," if k + 1 < len(r.undecided) else ""
                d = {"leaf": int(u.leaf), "action": u.action, "reason": u.reason}
                yield f"   {_dumps(d)}{sep}\n"
            yield f"  ]}}{',' if si + 1 < len(t.results) else ''}\n"
        yield f" ]}}{',' if ti + 1 < len(report.trees) else ''}\n"
    errors = [{"path": e.path, "error": e.message} for e in report.errors]
    yield f'], "errors": {_dumps(errors)}}}\n' if errors else "]}\n"


def to_json(report: Report) -> str:
    """The JSON report as one string; :func:`write_json` streams it to a file instead."""
    return "".join(_json_chunks(report))


def write_json(report: Report, path: str | os.PathLike[str]) -> None:
    """Stream the JSON report to ``path`` (temporary file and rename: atomic)."""
    with atomic_open(path) as fh:
        for chunk in _json_chunks(report):
            fh.write(chunk.encode("utf-8"))


# ----------------------------------------------------------------------------- JSON in


def load_report(path: str | os.PathLike[str]) -> Report:
    """Read a JSON report file (format version 1 or 2); see :meth:`Report.from_dict`.

    Raises
    ------
    InputError
        A file that cannot be read, is larger than :data:`MAX_REPORT_BYTES`,
        is not JSON or not a report.
    """
    doc = read_json(path, kind="report", max_bytes=MAX_REPORT_BYTES)
    return Report.from_dict(doc, path=path)


class _Reader:
    """Checks a report document field by field; errors name the file and the dotted place."""

    def __init__(self, path) -> None:
        self.path = None if path is None else os.fspath(path)

    def error(self, where: str, problem: str) -> InputError:
        return InputError(problem, path=self.path, where=where or None)

    def get(self, d: dict, key: str, kind, where: str, *, optional=False, default=None):
        if key not in d:
            if optional:
                return default
            raise self.error(where, f"missing key {key!r}")
        v = d[key]
        if kind is float:
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        elif kind is int:
            ok = isinstance(v, int) and not isinstance(v, bool)
        else:
            ok = isinstance(v, kind)
        if not ok and not (v is None and optional):
            raise self.error(f"{where}.{key}" if where else key, f"expected {_KIND[kind]}")
        return v

    def report(self, doc) -> Report:
        if not isinstance(doc, dict):
            raise self.error("", "a report is a JSON object")
        if doc.get("format") != REPORT_FORMAT:
            raise self.error("format", f"not a check report (format {REPORT_FORMAT!r} expected)")
        version = doc.get("format_version")
        if version not in (1, 2) or isinstance(version, bool):
            raise self.error(
                "format_version",
                f"unknown report format version {version!r}; this xain-verify reads 1 and 2",
            )
        self.version = version
        trees = self.get(doc, "trees", list, "")
        out = [self.tree(t, f"trees[{i}]") for i, t in enumerate(trees)]
        errors = []
        for i, e in enumerate(self.get(doc, "errors", list, "", optional=True, default=[])):
            if not isinstance(e, dict):
                raise self.error(f"errors[{i}]", "expected an object")
            w = f"errors[{i}]"
            errors.append(TreeError(self.get(e, "path", str, w), self.get(e, "error", str, w)))
        return Report(trees=out, time_s=float(self.get(doc, "time_s", float, "")), errors=errors)

    def tree(self, d, where: str) -> TreeReport:
        if not isinstance(d, dict):
            raise self.error(where, "expected an object")
        g = self.get
        nodes, leaves = g(d, "nodes", int, where), g(d, "leaves", int, where)
        names, grid = (), None
        if self.version >= 2:
            names = tuple(g(d, "feature_names", list, where))
            if not names or not all(isinstance(n, str) for n in names):
                raise self.error(f"{where}.feature_names", "expected a list of feature names")
            gd = g(d, "grid", dict, where, optional=True)
            if gd is not None:
                gw = f"{where}.grid"
                grid = (
                    g(gd, "offset", int, gw),
                    tuple(g(gd, "frames", list, gw)),
                    g(gd, "rows", int, gw),
                    g(gd, "cols", int, gw),
                )
                offset, frames, rows, cols = grid
                if min(offset, rows, cols) < 0 or offset + len(frames) * rows * cols > len(names):
                    raise self.error(gw, "the grid does not fit the features")
        else:
            names, grid = _shipped_layout(
                g(d, "schema", str, where), g(d, "schema_hash", str, where)
            )
        specs = g(d, "specs", list, where)
        self.n_features = len(names) if names else None
        self.grid = grid
        results = [self.spec(s, f"{where}.specs[{i}]") for i, s in enumerate(specs)]
        return TreeReport(
            path=g(d, "path", str, where, optional=True),
            content_hash=g(d, "content_hash", str, where),
            schema=g(d, "schema", str, where),
            schema_hash=g(d, "schema_hash", str, where),
            nodes=nodes,
            leaves=leaves,
            prepare_time_s=float(g(d, "prepare_time_s", float, where)),
            results=results,
            grid=grid,
            feature_names=names,
            not_checked=self._names(d, "shipped_not_checked", where),
        )

    def _names(self, d, key: str, where: str) -> tuple:
        names = self.get(d, key, list, where, optional=True, default=[]) or []
        if not all(isinstance(n, str) for n in names):
            raise self.error(f"{where}.{key}", "expected a list of spec names")
        return tuple(names)

    def spec(self, d, where: str) -> SpecResult:
        if not isinstance(d, dict):
            raise self.error(where, "expected an object")
        g = self.get
        counts = {k: g(d, k, int, where) for k in _COUNTS}
        counts["inherited"] = g(d, "inherited", int, where, optional=True, default=0)
        vs = g(d, "violations", list, where)
        us = g(d, "undecided", list, where)
        return SpecResult(
            name=g(d, "name", str, where),
            path=g(d, "path", str, where),
            file_hash=g(d, "file_hash", str, where),
            source=g(d, "source", str, where),
            parameters=g(d, "parameters", dict, where),
            **counts,
            violations=[self.violation(v, f"{where}.violations[{i}]") for i, v in enumerate(vs)],
            undecided=[self.undecided(u, f"{where}.undecided[{i}]") for i, u in enumerate(us)],
            time_s=float(g(d, "time_s", float, where)),
            solver_only=g(d, "solver_only", bool, where),
            stopped_at_first=g(d, "stopped_at_first", bool, where),
            non_vacuous=g(d, "non_vacuous", bool, where, optional=True),
        )

    def violation(self, d, where: str) -> Violation:
        if not isinstance(d, dict):
            raise self.error(where, "expected an object")
        g = self.get
        path = None
        if self.version == 1:
            w = g(d, "witness", list, where)
            witness = self._numbers(w, f"{where}.witness")
            path = self._strings(g(d, "path", list, where), f"{where}.path")
        else:
            witness = self.witness(g(d, "witness", dict, where), f"{where}.witness")
        return Violation(
            leaf=g(d, "leaf", int, where),
            action=g(d, "action", str, where),
            witness=witness,
            found_by=g(d, "found_by", str, where),
            path=path,
        )

    def undecided(self, d, where: str) -> Undecided:
        if not isinstance(d, dict):
            raise self.error(where, "expected an object")
        g = self.get
        path = g(d, "path", list, where, optional=True)
        return Undecided(
            leaf=g(d, "leaf", int, where),
            action=g(d, "action", str, where),
            reason=g(d, "reason", str, where),
            path=None if path is None else self._strings(path, f"{where}.path"),
        )

    def witness(self, d: dict, where: str) -> np.ndarray:
        n = self.n_features
        mask = _grid_mask(n, self.grid)
        out = np.zeros(n, dtype=np.float32)
        feats = self._numbers(self.get(d, "features", list, where), f"{where}.features")
        if feats.size != int((~mask).sum()):
            raise self.error(
                f"{where}.features", f"expected {int((~mask).sum())} numbers, got {feats.size}"
            )
        out[~mask] = feats
        if self.grid is not None:
            offset, frames, rows, cols = self.grid
            grid = self.get(d, "grid", list, where)
            if len(grid) != len(frames):
                raise self.error(f"{where}.grid", f"expected {len(frames)} frames")
            per = rows * cols
            for f, cells in enumerate(grid):
                ok = isinstance(cells, list) and all(
                    isinstance(c, int) and not isinstance(c, bool) and 0 <= c < per for c in cells
                )
                if not ok:
                    raise self.error(
                        f"{where}.grid[{f}]", f"expected a list of cell indices 0..{per - 1}"
                    )
                out[offset + f * per + np.asarray(cells, dtype=np.int64)] = 1
        return out

    def _numbers(self, values: list, where: str) -> np.ndarray:
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            raise self.error(where, "expected a list of numbers")
        if self.n_features is not None and self.version == 1 and len(values) != self.n_features:
            raise self.error(where, f"expected {self.n_features} numbers, got {len(values)}")
        try:
            x = np.asarray(values, dtype=np.float64)
        except OverflowError:  # an integer beyond float64
            raise self.error(where, "a witness value is not a float32 value") from None
        with np.errstate(over="ignore"):
            x32 = x.astype(np.float32)
        if not np.array_equal(x32.astype(np.float64), x):
            raise self.error(where, "a witness value is not a float32 value")
        return x32

    def _strings(self, values: list, where: str) -> list:
        if not all(isinstance(v, str) for v in values):
            raise self.error(where, "expected a list of strings")
        return list(values)


_COUNTS = ("leaves", "unreachable", "allowed", "by_intervals", "z3_queries")
_KIND = {
    int: "an integer",
    float: "a number",
    str: "a string",
    bool: "true or false",
    list: "a list",
    dict: "an object",
}


def _shipped_layout(schema_name: str, schema_hash: str) -> tuple[tuple, tuple | None]:
    """Feature names and grid of a shipped schema with this hash (version-1 reports); else none."""
    from ..model import load_schema

    try:
        schema = load_schema(schema_name) if schema_name.isidentifier() else None
    except InputError:
        schema = None
    if schema is None or schema.hash != schema_hash:
        return (), None
    return tuple(schema.feature_names), _grid_tuple(schema)
