"""Policy schemas: what a tree's features and actions mean.

A schema is a TOML data file (``xain_verify/model/schemas/NAME.toml`` for the
shipped ones, or any path). It names every feature with its kind and domain,
describes the occupancy grid that the spec language and the repairs reason
about, and lists the actions with their velocities and tags.

Names stay names: a schema reference inside a data file (a tree's
``schema.name``) is resolved by :func:`registered_schema`, which accepts a
registered name only, never a path. A schema file is read only when a person
names it: :func:`load_schema` with a path, ``-s/--schema FILE`` on the
command line.
"""

from __future__ import annotations

import math
import os
import re
import string
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .. import _float32
from .._io import TableReader, canonical_json, read_toml, resolve_data_file, sha256_hex
from .._limits import MAX_ACTIONS, MAX_SCHEMA_FEATURES, MAX_SCHEMA_NAME_LENGTH
from ..exceptions import InputError

__all__ = [
    "KNOWN_TAGS",
    "NAME_PATTERN",
    "Action",
    "Feature",
    "Grid",
    "Robot",
    "Schema",
    "available_schemas",
    "load_schema",
    "registered_schema",
]

_SCHEMA_DIR = Path(__file__).with_name("schemas")
#: A schema name: ASCII lower-case letters, digits, ``-`` and ``_``, starting
#: with a letter, at most 64 characters. No ``/``, ``.`` or ``\\``: never a path.
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_-]{0,63}")

#: Tags with a fixed meaning; each is checked against the action's velocities.
KNOWN_TAGS = {
    "forward": lambda v, w: v > 0,
    "stop": lambda v, w: v == 0 and w == 0,
    "rotate-left": lambda v, w: v == 0 and w > 0,
    "rotate-right": lambda v, w: v == 0 and w < 0,
    "left": lambda v, w: w > 0,
    "right": lambda v, w: w < 0,
    "slow": None,  # a naming convention only: no velocity rule
}

_FEATURE_KINDS = ("real", "int", "binary")
#: Integral bounds stay exact in float32 up to this magnitude.
_INT_LIMIT = 2**24


@dataclass(frozen=True)
class Feature:
    """One state feature.

    Attributes
    ----------
    name : str
        Readable name, e.g. ``goal_dist`` or ``occ[t-1][r2][c7]``.
    kind : {"real", "int", "binary"}
        ``int`` features take integer values in ``[low, high]``; ``binary`` ones 0 or 1.
    low, high : float
        The feature's domain, bounds included.
    unit : str
        Physical unit, empty if none.
    description : str
        One sentence a person can read.
    """

    name: str
    kind: str
    low: float
    high: float
    unit: str = ""
    description: str = ""


@dataclass(frozen=True)
class Action:
    """One discrete action: a constant (v, w) command for one control step."""

    index: int
    name: str
    v: float
    w: float
    tags: frozenset[str] = field(default_factory=frozenset)


@dataclass(frozen=True)
class Robot:
    """The robot's footprint and control period (a schema's optional ``[robot]`` table).

    The footprint is a ``length_m x width_m`` rectangle centred on the pose, its
    length along the heading; the grid's rings and sectors are measured from the
    same centre (the lidar's origin). Each action is held for
    ``control_period_s`` seconds. Spec generation reads these
    (:func:`xain_verify.specgen.footprint_cells`); they are not part of
    :attr:`Schema.hash`, which covers what a tree's routing and actions mean
    (features, grid, actions), so adding them leaves every recorded tree valid.
    A generated spec records the geometry it assumed in its own text, and a
    certificate records that file's hash.
    """

    length_m: float
    width_m: float
    control_period_s: float


@dataclass(frozen=True)
class Grid:
    """A radial occupancy grid repeated over several frames.

    ``index(frame, row, col)`` is ``offset + frame * rows * cols + row * cols + col``;
    frame 0 is the newest (``t``), row 0 the nearest ring, column 0 the rightmost sector.
    """

    offset: int
    frames: tuple[str, ...]
    rows: int
    cols: int
    row_edges_m: tuple[float, ...]
    col_edges_deg: tuple[float, ...]
    name_format: str
    description: str = ""

    @property
    def cells_per_frame(self) -> int:
        return self.rows * self.cols

    @property
    def size(self) -> int:
        return len(self.frames) * self.cells_per_frame

    def index(self, frame: int, row: int, col: int) -> int:
        """Feature index of one cell."""
        if not (0 <= frame < len(self.frames) and 0 <= row < self.rows and 0 <= col < self.cols):
            raise IndexError(f"grid cell ({frame}, {row}, {col}) out of range")
        return self.offset + frame * self.cells_per_frame + row * self.cols + col

    def indices(self, frame: int) -> np.ndarray:
        """Feature indices of one frame as a ``(rows, cols)`` array."""
        start = self.offset + frame * self.cells_per_frame
        return np.arange(start, start + self.cells_per_frame).reshape(self.rows, self.cols)

    def cell_name(self, frame: int, row: int, col: int) -> str:
        return self.name_format.format(frame=self.frames[frame], row=row, col=col)


class Schema:
    """A policy schema: features, occupancy grid and actions.

    Build one with :func:`load_schema`. Two schemas with the same content have
    the same :attr:`hash`, whatever file they came from.
    """

    def __init__(
        self,
        *,
        name: str,
        version: int,
        description: str,
        features: tuple[Feature, ...],
        actions: tuple[Action, ...],
        grid: Grid | None,
        source: str | None = None,
        robot: Robot | None = None,
    ) -> None:
        self.name = name
        self.version = version
        self.description = description
        self.features = features
        self.actions = actions
        self.grid = grid
        self.source = source
        #: The footprint and control period, or None when the file has no ``[robot]`` table.
        self.robot = robot
        self._feature_index = {f.name: i for i, f in enumerate(features)}
        self._action_index = {a.name: a.index for a in actions}

    def __repr__(self) -> str:
        return f"Schema({self.name!r}, n_features={self.n_features}, n_actions={self.n_actions})"

    @property
    def n_features(self) -> int:
        return len(self.features)

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def feature_names(self) -> list[str]:
        return list(self._names[0])  # a fresh list: callers may own it

    @property
    def action_names(self) -> list[str]:
        return list(self._names[1])

    @cached_property
    def _names(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        # Read inside fix and check loops; the schema is immutable.
        return tuple(f.name for f in self.features), tuple(a.name for a in self.actions)

    @cached_property
    def low(self) -> np.ndarray:
        """Lower bound of every feature's domain, shape ``(n_features,)``."""
        return np.array([f.low for f in self.features], dtype=np.float64)

    @cached_property
    def high(self) -> np.ndarray:
        """Upper bound of every feature's domain, shape ``(n_features,)``."""
        return np.array([f.high for f in self.features], dtype=np.float64)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The domain as float32 states: what an env emits and what a certificate covers.

        A state is float32 (trees route float32 input), so the domain of a real
        feature is the set of values a float32 cast of some ``x`` in
        ``[low, high]`` can produce: ``float32(low) .. float32(high)``, every
        float32 value in between (:func:`xain_verify._float32.cast`). Each end
        rounds to nearest, which is outward when the nearest float32 lies
        outside (``float32(pi) > pi``). Integral features keep their integer
        bounds, exact in float32. Every env's ``observation_space`` is
        ``Box(*schema.observation_bounds())`` and the verifier's domain is the
        same pair (:func:`xain_verify.verify.domain_bounds`).

        Returns
        -------
        low, high : ndarray of shape (n_features,), float32
            Fresh arrays, bounds included.
        """
        low, high = self._observation_bounds
        return low.copy(), high.copy()

    @cached_property
    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low = np.empty(self.n_features, np.float32)
        high = np.empty(self.n_features, np.float32)
        for i, f in enumerate(self.features):
            low[i], high[i] = _float32.cast(f.low, f.high)
        return low, high

    @cached_property
    def integral(self) -> np.ndarray:
        """Boolean mask of the features restricted to integer values (int and binary)."""
        return np.array([f.kind != "real" for f in self.features])

    def feature_index(self, name: str) -> int:
        try:
            return self._feature_index[name]
        except KeyError:
            raise KeyError(f"schema {self.name!r} has no feature {name!r}") from None

    def action_index(self, name: str) -> int:
        try:
            return self._action_index[name]
        except KeyError:
            raise KeyError(f"schema {self.name!r} has no action {name!r}") from None

    def actions_with_tag(self, tag: str) -> list[int]:
        """Indices of the actions carrying ``tag``."""
        return [a.index for a in self.actions if tag in a.tags]

    def to_dict(self) -> dict:
        """Plain-data form; its canonical JSON is what :attr:`hash` covers."""
        return {
            "name": self.name,
            "version": self.version,
            "description": self.description,
            "features": [
                {"name": f.name, "kind": f.kind, "low": f.low, "high": f.high, "unit": f.unit}
                for f in self.features
            ],
            "grid": None
            if self.grid is None
            else {
                "offset": self.grid.offset,
                "frames": list(self.grid.frames),
                "rows": self.grid.rows,
                "cols": self.grid.cols,
                "row_edges_m": list(self.grid.row_edges_m),
                "col_edges_deg": list(self.grid.col_edges_deg),
            },
            "actions": [
                {"name": a.name, "v": a.v, "w": a.w, "tags": sorted(a.tags)} for a in self.actions
            ],
        }

    @cached_property
    def hash(self) -> str:
        """``sha256:`` content hash of the schema (names, domains, grid, actions)."""
        return sha256_hex(canonical_json(self.to_dict()))

    def sample(self, n: int, *, random_state: np.random.Generator | int | None = None):
        """Draw ``n`` states uniformly from the schema's domain (float32, integers where integral)."""
        rng = np.random.default_rng(random_state)
        x = rng.uniform(self.low, self.high, size=(n, self.n_features))
        integral = self.integral
        x[:, integral] = rng.integers(
            self.low[integral].astype(np.int64),
            self.high[integral].astype(np.int64) + 1,
            size=(n, int(integral.sum())),
        )
        return x.astype(np.float32)


def available_schemas() -> list[str]:
    """Names of the schemas shipped with xain-verify."""
    return sorted(p.stem for p in _SCHEMA_DIR.glob("*.toml"))


def load_schema(name_or_path: str | os.PathLike[str] | Schema) -> Schema:
    """Load a schema by shipped name (e.g. ``"crowdnav"``) or from a TOML file.

    Raises
    ------
    InputError
        If the name is unknown or the file is malformed; the message names the
        file and the key.
    """
    if isinstance(name_or_path, Schema):
        return name_or_path
    path = resolve_data_file(name_or_path, folder=_SCHEMA_DIR, kind="schema")
    return _cached_load(path.resolve())


def registered_schema(name) -> Schema:
    """The shipped schema called ``name``, for a reference read from a data file.

    ``name`` must match :data:`NAME_PATTERN` and be one of
    :func:`available_schemas`; it is checked before any file is touched, so a
    path (``"../../etc/passwd"``) is refused without being opened.

    Raises
    ------
    InputError
        If ``name`` is not a registered schema name.
    """
    fix = "use a shipped schema name, or give the schema file explicitly (-s/--schema FILE)"
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:57] + "..."
        raise InputError(f"{shown} is not a schema name (a name, never a path)", fix=fix)
    if name not in available_schemas():
        names = ", ".join(available_schemas())
        raise InputError(f"unknown schema {name!r} (shipped: {names})", fix=fix)
    return _cached_load((_SCHEMA_DIR / f"{name}.toml").resolve())


_CACHE: dict[tuple[Path, float], Schema] = {}


def _cached_load(path: Path) -> Schema:
    try:
        key = (path, path.stat().st_mtime)
    except OSError as exc:
        raise InputError(f"cannot read schema file ({exc.strerror})", path=path) from None
    if key not in _CACHE:
        data, _ = read_toml(path, kind="schema")
        _CACHE[key] = _SchemaParser(path, data).parse()
    return _CACHE[key]


class _SchemaParser(TableReader):
    """Turns the TOML tables of a schema file into a :class:`Schema`, key by key."""

    def parse(self) -> Schema:
        d = self.table(
            self.data,
            "",
            {"name", "version", "description", "features", "grid", "actions", "robot"},
        )
        name = self.get(d, "name", str, "")
        if not NAME_PATTERN.fullmatch(name):
            raise self.error(
                "name",
                f"{name[:60]!r} is not a valid schema name",
                fix="use lower-case ASCII letters, digits, - and _, starting with a letter",
            )
        version = self.get(d, "version", int, "", default=1)
        description = self.get(d, "description", str, "", default="")
        listed = self.get(d, "features", list, "")
        if len(listed) > MAX_SCHEMA_FEATURES:
            raise self.error("features", f"more than {MAX_SCHEMA_FEATURES:,} features")
        features = [self.feature(i, t) for i, t in enumerate(listed)]
        grid = None
        if "grid" in d:
            grid = self.grid(self.get(d, "grid", dict, ""))
            if grid.offset != len(features):
                raise self.error(
                    "grid.offset",
                    f"the grid must start right after the {len(features)} listed features",
                    fix=f"set offset = {len(features)}",
                )
            for frame in range(len(grid.frames)):
                for row in range(grid.rows):
                    for col in range(grid.cols):
                        features.append(
                            Feature(
                                name=grid.cell_name(frame, row, col),
                                kind="binary",
                                low=0.0,
                                high=1.0,
                                description=grid.description,
                            )
                        )
        names = [f.name for f in features]
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise self.error("features", f"feature name {dup!r} is used twice")
        listed = self.get(d, "actions", list, "")
        if len(listed) > MAX_ACTIONS:
            raise self.error("actions", f"more than {MAX_ACTIONS:,} actions")
        actions = [self.action(i, t) for i, t in enumerate(listed)]
        if not actions:
            raise self.error("actions", "a schema needs at least one action")
        if len({a.name for a in actions}) != len(actions):
            raise self.error("actions", "action names must be unique")
        return Schema(
            name=name,
            version=version,
            description=description,
            features=tuple(features),
            actions=tuple(actions),
            grid=grid,
            source=str(self.path),
            robot=self.robot(self.get(d, "robot", dict, "")) if "robot" in d else None,
        )

    def robot(self, t: dict) -> Robot:
        self.table(t, "robot", {"length_m", "width_m", "control_period_s"})
        values = {}
        for key in ("length_m", "width_m", "control_period_s"):
            x = float(self.get(t, key, (int, float), "robot"))
            if not (math.isfinite(x) and 0 < x <= 100):
                raise self.error(f"robot.{key}", f"expected a number in (0, 100], got {x!r}")
            values[key] = x
        return Robot(**values)

    def feature(self, i: int, t) -> Feature:
        where = f"features[{i}]"
        self.table(t, where, {"name", "kind", "low", "high", "unit", "description"})
        kind = self.get(t, "kind", str, where)
        if kind not in _FEATURE_KINDS:
            raise self.error(
                f"{where}.kind", f"unknown kind {kind!r}", fix="use real, int or binary"
            )
        low = float(self.get(t, "low", (int, float), where, default=0))
        high = float(self.get(t, "high", (int, float), where, default=1))
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise self.error(where, "the domain needs finite low <= high")
        # States are float32: bounds beyond float32 could not be emitted, and
        # integers beyond 2^24 would not be exact.
        limit = _float32.MAX if kind == "real" else float(_INT_LIMIT)
        if not (-limit <= low and high <= limit):
            raise self.error(where, f"the bounds must lie within +-{limit:g} (exact in float32)")
        if kind != "real" and not (low.is_integer() and high.is_integer()):
            raise self.error(where, f"a {kind} feature needs integer bounds")
        return Feature(
            name=self._name(t, where),
            kind=kind,
            low=low,
            high=high,
            unit=self.get(t, "unit", str, where, default=""),
            description=self.get(t, "description", str, where, default=""),
        )

    def grid(self, t: dict) -> Grid:
        self.table(
            t,
            "grid",
            {
                "offset",
                "frames",
                "rows",
                "cols",
                "row_edges_m",
                "col_edges_deg",
                "name_format",
                "description",
            },
        )
        rows = self.get(t, "rows", int, "grid")
        cols = self.get(t, "cols", int, "grid")
        if rows < 1 or cols < 1 or rows * cols > MAX_SCHEMA_FEATURES:
            raise self.error(
                "grid", f"expected rows, cols >= 1 and at most {MAX_SCHEMA_FEATURES:,} cells in all"
            )
        row_edges = [float(x) for x in self.get(t, "row_edges_m", list, "grid")]
        col_edges = [float(x) for x in self.get(t, "col_edges_deg", list, "grid")]
        if len(row_edges) != rows + 1 or sorted(row_edges) != row_edges:
            raise self.error("grid.row_edges_m", f"expected {rows + 1} increasing edges")
        if len(col_edges) != cols + 1 or sorted(col_edges) != col_edges:
            raise self.error("grid.col_edges_deg", f"expected {cols + 1} increasing edges")
        frames = self.get(t, "frames", list, "grid")
        if not frames or not all(isinstance(f, str) for f in frames):
            raise self.error("grid.frames", "expected a list of frame names, newest first")
        if len(frames) * rows * cols > MAX_SCHEMA_FEATURES:
            raise self.error("grid", f"more than {MAX_SCHEMA_FEATURES:,} cells in all")
        fmt = self._name_format(self.get(t, "name_format", str, "grid"))
        return Grid(
            offset=self.get(t, "offset", int, "grid"),
            frames=tuple(frames),
            rows=rows,
            cols=cols,
            row_edges_m=tuple(row_edges),
            col_edges_deg=tuple(col_edges),
            name_format=fmt,
            description=self.get(t, "description", str, "grid", default=""),
        )

    def _name_format(self, fmt: str) -> str:
        """A cell-name template: only ``{frame}``, ``{row}``, ``{col}``, widths below 100.

        No attribute or index lookups (``{row.__class__}``) and no huge widths
        (``{row:999999999}``): a schema is data, formatting it must not
        evaluate names or allocate without bound.
        """
        try:
            fields = list(string.Formatter().parse(fmt))
        except ValueError as exc:
            raise self.error("grid.name_format", f"bad format string ({exc})") from None
        for _, name, spec, conversion in fields:
            if name is None:
                continue
            if name not in ("frame", "row", "col") or conversion or "{" in (spec or ""):
                raise self.error(
                    "grid.name_format",
                    f"field {{{name}}} is not allowed",
                    fix="use {frame}, {row} and {col}, optionally with a width such as {row:02d}",
                )
            if any(len(w) > 2 for w in re.findall(r"\d+", spec or "")):
                raise self.error("grid.name_format", f"width in {{{name}:{spec}}} is over 99")
        try:
            fmt.format(frame="t", row=0, col=0)
        except (KeyError, IndexError, ValueError) as exc:
            raise self.error("grid.name_format", f"bad format string ({exc})") from None
        if len(fmt) > MAX_SCHEMA_NAME_LENGTH:
            raise self.error("grid.name_format", f"longer than {MAX_SCHEMA_NAME_LENGTH} characters")
        return fmt

    def action(self, i: int, t) -> Action:
        where = f"actions[{i}]"
        self.table(t, where, {"name", "v", "w", "tags"})
        v = float(self.get(t, "v", (int, float), where))
        w = float(self.get(t, "w", (int, float), where))
        tags = frozenset(self.get(t, "tags", list, where, default=[]))
        for tag in tags:
            rule = KNOWN_TAGS.get(tag, None)
            if rule is not None and not rule(v, w):
                raise self.error(f"{where}.tags", f"tag {tag!r} does not fit v={v}, w={w}")
        for tag, rule in KNOWN_TAGS.items():
            if rule is not None and rule(v, w) and tag not in tags:
                raise self.error(f"{where}.tags", f"v={v}, w={w} calls for the tag {tag!r}")
        return Action(index=i, name=self._name(t, where), v=v, w=w, tags=tags)

    def _name(self, t: dict, where: str) -> str:
        name = self.get(t, "name", str, where)
        if not 0 < len(name) <= MAX_SCHEMA_NAME_LENGTH:
            raise self.error(f"{where}.name", f"expected 1 to {MAX_SCHEMA_NAME_LENGTH} characters")
        return name
