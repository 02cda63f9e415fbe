"""The JSON report (format ``xain-check-report``): written streaming, read back checked.

Documented in ``specs/README.md``. Version 2 stores a witness compactly: the
non-grid features as numbers and, per grid frame, the list of occupied cells.
Version 1 (a full list of numbers per witness, plus the path and a
name-to-value view) is still read by :func:`load_report` /
:meth:`~._report.Report.from_dict`.
"""

from __future__ import annotations

import json
import os
from dataclasses import fields

import numpy as np

from .._io import atomic_open
from ..exceptions import InputError
from ._report import (
    REPORT_FORMAT,
    REPORT_VERSION,
    Report,
    SpecResult,
    TreeReport,
    Undecided,
    Violation,
    _grid_mask,
    _grid_tuple,
    _tree_identity,
    versions,
)

__all__ = ["load_report", "to_json", "write_json"]

#: Largest report file :func:`load_report` reads (a 100k-node tree's report is a few MB).
MAX_REPORT_BYTES = 512 * 2**20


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
    yield "]}\n"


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
    try:
        size = os.stat(path).st_size
        if size > MAX_REPORT_BYTES:
            raise InputError(
                f"report file is {size} bytes, more than the limit {MAX_REPORT_BYTES}", path=path
            )
        with open(path, "rb") as fh:
            data = fh.read(MAX_REPORT_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read report file ({exc.strerror})", path=path) from None
    try:
        doc = json.loads(data, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:
        raise InputError(f"not valid JSON ({exc})", path=path) from None
    return Report.from_dict(doc, path=path)


def _no_constant(name):
    raise ValueError(f"{name} is not a number JSON allows")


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
        return Report(trees=out, time_s=float(self.get(doc, "time_s", float, "")))

    def tree(self, d, where: str) -> TreeReport:
        if not isinstance(d, dict):
            raise self.error(where, "expected an object")
        g = self.get
        nodes, leaves = g(d, "nodes", int, where), g(d, "leaves", int, where)
        names, grid = (), None
        if self.version >= 2:
            names = tuple(g(d, "feature_names", list, where))
            if not all(isinstance(n, str) for n in names):
                raise self.error(f"{where}.feature_names", "expected a list of strings")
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
        )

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
        x = np.asarray(values, dtype=np.float64)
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
    from ..model._schema import load_schema

    try:
        schema = load_schema(schema_name) if schema_name.isidentifier() else None
    except InputError:
        schema = None
    if schema is None or schema.hash != schema_hash:
        return (), None
    return tuple(schema.feature_names), _grid_tuple(schema)
