"""Scenario files: the worlds the robot navigates, as TOML data.

A scenario is a TOML file; the shipped ones live in ``sim/scenarios/`` at the
top of the repository and are loaded by name. Lengths are in metres, angles
in degrees, speeds in m/s. A value written ``[low, high]`` instead of a
number is drawn uniformly at every reset with the env's ``np_random``.

Top-level keys: ``name`` (defaults to the file name), ``description``,
``stage`` (position in the training curriculum, an integer), ``heldout``
(``true`` for evaluation-only worlds, which never have a stage),
``max_steps`` (default 500).

Tables:

``[arena]``
    ``size = [width, height]``, ``center = [x, y]`` (default ``[0, 0]``),
    ``walls`` (default ``true``: 0.2 m walls just outside the arena).
``[start]``
    ``x``, ``y``, ``heading`` (0 = +x, 90 = +y).
``[goal]``
    Either ``x`` and ``y``, or ``distance`` from the start in a uniformly
    drawn direction (kept inside the arena).
``[[obstacles]]``
    ``kind = "box"`` with ``center``, ``size = [sx, sy]``, ``yaw``;
    ``kind = "cylinder"`` with ``center``, ``radius``;
    ``kind = "wall"`` with ``from``, ``to``, ``thickness`` (default 0.1).
``[[random_obstacles]]``
    ``kind`` (box or cylinder), ``count``, ``size`` (box side) or ``radius``,
    ``region = [xmin, ymin, xmax, ymax]`` (default the arena); placed clear
    of the start and the goal.
``[[pedestrians]]``
    ``route = [[x, y], ...]`` (walked as a loop from the first point),
    ``speed``, ``radius`` (default 0.25).
``[[random_pedestrians]]``
    ``count``, ``speed``, ``radius``, ``waypoints`` (route length, default
    2), ``region``; routes are drawn in free space, starting clear of the robot.

Every problem is an :class:`~xain_verify.exceptions.InputError` naming the
file and the key: unknown or mistyped keys, a start or goal inside an
obstacle, a pedestrian faster than the robot's top speed (1 m/s).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import TableReader, read_toml, repo_data_dir, resolve_data_file
from .._limits import (
    MAX_EPISODE_STEPS,
    MAX_EXTENT,
    MAX_OBSTACLES,
    MAX_PEDESTRIANS,
    MAX_RANDOM_OBSTACLES,
    MAX_WAYPOINTS,
)
from ..exceptions import InputError
from ._scene import (
    ROBOT_WIDTH,
    Box,
    Cylinder,
    box_array,
    circle_array,
    footprint_clearance,
    point_clearance,
    wall_box,
)

__all__ = [
    "ROBOT_MAX_SPEED",
    "SCENARIO_DIR",
    "Layout",
    "Scenario",
    "available_scenarios",
    "curriculum",
    "load_scenario",
    "parse_scenario_data",
    "scene_from_options",
    "suite",
]

#: The folder of the shipped scenarios (the package is installed editable).
SCENARIO_DIR = repo_data_dir("sim", "scenarios")
#: The robot's top linear speed (m/s); no pedestrian may be faster.
ROBOT_MAX_SPEED = 1.0
_WALL = 0.2  # thickness of the arena's boundary walls (m)
_START_CLEARANCE = 0.1  # free space around the start footprint (m)
_GOAL_CLEARANCE = ROBOT_WIDTH / 2 + 0.05  # the robot centre must fit at the goal (m)
_PLACE_CLEARANCE = 0.6  # random obstacles and pedestrians keep this far from start and goal (m)
#: The start footprint keeps this far from a fixed-route pedestrian's first point
#: (m): more than a pedestrian at the top speed (1 m/s) closes in one 0.1 s step.
_WALKER_CLEARANCE = 0.3
#: A scenario's max_steps is at most this (xain_verify._limits).
_TRIES = 200  # attempts at a free start or goal
#: A goal is drawn farther than this from the start: the env's default goal tolerance.
#: Closer, the episode would be over before the policy acts; the shipped specs'
#: ``assume = "goal_dist > 0.3"`` relies on it (specs/README.md, "File format").
MIN_GOAL_DISTANCE = 0.3
_BATCH = 16  # candidate positions drawn for each random obstacle or waypoint

Range = tuple[float, float]


@dataclass(frozen=True)
class Layout:
    """One sampled episode layout: what the env builds at reset.

    Attributes
    ----------
    start : ndarray of shape (3,)
        Robot pose ``x, y, heading`` (rad).
    goal : ndarray of shape (2,)
    boxes, circles : ndarray
        All static shapes (see :mod:`._scene`), arena walls included.
    routes : list of ndarray of shape (k, 2)
    speeds, radii : ndarray of shape (n_pedestrians,)
    """

    start: np.ndarray
    goal: np.ndarray
    boxes: np.ndarray
    circles: np.ndarray
    routes: list
    speeds: np.ndarray
    radii: np.ndarray


@dataclass(frozen=True)
class _RandomGroup:
    kind: str
    count: int
    size: Range
    region: tuple[float, float, float, float]
    speed: Range = (0.0, 0.0)
    waypoints: int = 2


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file; build one with :func:`load_scenario`.

    Attributes
    ----------
    name, description : str
    path : Path or None
    stage : int or None
        Position in the training curriculum; None for held-out worlds.
    heldout : bool
        True for evaluation-only worlds (never in :func:`curriculum`).
    max_steps : int
        Step limit; the episode is truncated after it.
    arena : tuple
        ``(xmin, ymin, xmax, ymax)`` of the free interior.
    boxes, cylinders : tuple
        The fixed obstacles (walls are boxes), arena walls included.
    """

    name: str
    description: str
    path: Path | None
    stage: int | None
    heldout: bool
    max_steps: int
    arena: tuple[float, float, float, float]
    boxes: tuple[Box, ...]
    cylinders: tuple[Cylinder, ...]
    start: dict
    goal: dict
    pedestrians: tuple = ()
    random_obstacles: tuple[_RandomGroup, ...] = ()
    random_pedestrians: tuple[_RandomGroup, ...] = ()
    _arrays: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_arrays", (box_array(self.boxes), circle_array(self.cylinders)))

    def sample(self, rng: np.random.Generator) -> Layout:
        """Draw one layout with ``rng`` (the env's ``np_random``).

        Raises
        ------
        InputError
            If no free start or goal is found in the scenario's ranges.
        """
        boxes, circles = self._arrays
        start = self._sample_start(rng, boxes, circles)
        goal = self._sample_goal(rng, start, boxes, circles)
        extra_boxes, extra_circles = [], []
        keep = np.vstack([start[:2], goal])

        def far_from_keep(xy, margin):
            d = np.hypot(xy[:, None, 0] - keep[:, 0], xy[:, None, 1] - keep[:, 1])
            return d.min(axis=1) > margin

        # Candidates are drawn in batches and the first fitting one of each is kept.
        for group in self.random_obstacles:
            n = (group.count, _BATCH)
            xy = _uniform_points(rng, group.region, n)
            if group.kind == "cylinder":
                r = rng.uniform(*group.size, size=n)
                shapes, far = np.concatenate([xy, r[..., None]], axis=-1), r
            else:
                size = rng.uniform(*group.size, size=(*n, 2))
                yaw = rng.uniform(-np.pi, np.pi, size=n)
                shapes = np.concatenate([xy, size / 2, yaw[..., None]], axis=-1)
                far = np.hypot(size[..., 0], size[..., 1]) / 2
            ok = far_from_keep(xy.reshape(-1, 2), far.ravel() + _PLACE_CLEARANCE + 0.3)
            ok = ok.reshape(n)
            chosen = shapes[np.arange(group.count), np.argmax(ok, axis=1)][ok.any(axis=1)]
            (extra_circles if group.kind == "cylinder" else extra_boxes).extend(chosen)
        if extra_boxes:
            boxes = np.vstack([boxes, np.array(extra_boxes)])
        if extra_circles:
            circles = np.vstack([circles, np.array(extra_circles)])
        routes = [np.asarray(p["route"], float) for p in self.pedestrians]
        speeds = [p["speed"] for p in self.pedestrians]
        radii = [p["radius"] for p in self.pedestrians]
        for group in self.random_pedestrians:
            n = (group.count, group.waypoints, _BATCH)
            r = rng.uniform(*group.size, size=group.count)
            v = rng.uniform(*group.speed, size=group.count)
            xy = _uniform_points(rng, group.region, n)
            ok = point_clearance(xy.reshape(-1, 2), boxes, circles).reshape(n)
            ok = ok > r[:, None, None] + 0.2
            # The walk starts clear of the robot and the goal.
            ok[:, 0] &= far_from_keep(xy[:, 0].reshape(-1, 2), np.repeat(r, _BATCH) + 1.0).reshape(
                group.count, _BATCH
            )
            pick = np.argmax(ok, axis=2)
            found = ok.any(axis=2)
            for i in range(group.count):
                route = xy[i, np.arange(group.waypoints), pick[i]][found[i]]
                if found[i, 0]:
                    routes.append(route)
                    speeds.append(float(v[i]))
                    radii.append(float(r[i]))
        return Layout(
            start=start,
            goal=goal,
            boxes=boxes,
            circles=circles,
            routes=routes,
            speeds=np.array(speeds, float),
            radii=np.array(radii, float),
        )

    def _walkers(self) -> np.ndarray:
        """Where the fixed-route pedestrians stand at reset, as circles ``(n, 3)``."""
        return np.array([(*p["route"][0], p["radius"]) for p in self.pedestrians], float).reshape(
            -1, 3
        )

    def _sample_start(self, rng, boxes, circles) -> np.ndarray:
        s = self.start
        walkers = self._walkers()
        for _ in range(_TRIES):
            pose = np.array([_draw(rng, s["x"]), _draw(rng, s["y"]), _draw(rng, s["heading"])])
            gaps = footprint_clearance(pose, boxes, circles)
            if gaps.size and gaps.min() <= _START_CLEARANCE:
                continue
            # A fixed-route pedestrian walks from its first point at once: keep clear of it.
            near = footprint_clearance(pose, np.zeros((0, 5)), walkers)
            if not near.size or near.min() > _WALKER_CLEARANCE:
                return pose
        raise InputError(
            "no free start: every start drawn lies inside an obstacle or next to a "
            "pedestrian's first route point",
            path=self.path,
            where="start",
            fix="move the start or its range into free space",
        )

    def _sample_goal(self, rng, start, boxes, circles) -> np.ndarray:
        g = self.goal
        xmin, ymin, xmax, ymax = self.arena
        walkers = self._walkers()
        for _ in range(_TRIES):
            if "distance" in g:
                d, a = _draw(rng, g["distance"]), float(rng.uniform(-np.pi, np.pi))
                goal = start[:2] + d * np.array([np.cos(a), np.sin(a)])
                m = _GOAL_CLEARANCE
                if not (xmin + m <= goal[0] <= xmax - m and ymin + m <= goal[1] <= ymax - m):
                    continue
            else:
                goal = np.array([_draw(rng, g["x"]), _draw(rng, g["y"])])
            if (
                np.hypot(*(goal - start[:2])) > MIN_GOAL_DISTANCE
                and point_clearance(goal[None], boxes, circles)[0] > _GOAL_CLEARANCE
                and point_clearance(goal[None], np.zeros((0, 5)), walkers)[0] > _GOAL_CLEARANCE
            ):
                return goal
        raise InputError(
            "no free goal: every goal drawn lies inside an obstacle, on a "
            f"pedestrian's first route point or within {MIN_GOAL_DISTANCE} m of the start",
            path=self.path,
            where="goal",
            fix="move the goal or its range into free space",
        )


@dataclass(frozen=True)
class _Scene:
    """What ``CrowdNavEnv.reset(options=...)`` injects; see :func:`scene_from_options`."""

    layout: Layout | None = None
    previous_action: int | None = None
    history: tuple = ()


_SCENE_KEYS = {"layout", "previous_action", "history"}


def scene_from_options(options, *, n_actions: int) -> _Scene:
    """Validate the scene given to ``CrowdNavEnv.reset(options=...)``.

    Keys (all optional; without them ``reset`` samples the scenario as usual):

    ``layout``
        A full :class:`Layout` (start pose, goal, static boxes and circles,
        pedestrian routes, speeds and radii) used instead of a sample of the
        scenario; the scenario still gives the arena (for pictures) and the
        step limit.
    ``previous_action``
        The action reported as taken before the first step (default 3, stop).
    ``history``
        Up to two earlier robot poses ``(x, y, heading)``, newest first: the
        t-1 and t-2 frames of the first observation are sensed there (with
        the pedestrians where they stand at reset) instead of repeating the
        t frame. Witness replay uses it to give a state its past.

    Raises
    ------
    InputError
        On unknown keys or malformed values.
    """
    if options is None:
        return _Scene()
    if not isinstance(options, dict):
        raise InputError("reset options must be a dict")
    unknown = set(options) - _SCENE_KEYS
    if unknown:
        raise InputError(
            f"unknown reset option(s) {', '.join(sorted(unknown))}",
            fix=f"use {', '.join(sorted(_SCENE_KEYS))}",
        )
    layout = options.get("layout")
    if layout is not None and not isinstance(layout, Layout):
        raise InputError("reset option 'layout' must be a xain_verify.sim.Layout")
    prev = options.get("previous_action")
    if prev is not None:
        if isinstance(prev, bool) or not isinstance(prev, int | np.integer):
            raise InputError(f"reset option 'previous_action' must be an int, got {prev!r}")
        if not 0 <= prev < n_actions:
            raise InputError(f"previous_action {prev} is outside Discrete({n_actions})")
        prev = int(prev)
    history = tuple(np.asarray(p, float).reshape(3) for p in options.get("history", ()))
    if len(history) > 2 or any(not np.isfinite(p).all() for p in history):
        raise InputError("reset option 'history' takes at most two finite (x, y, heading) poses")
    return _Scene(layout, prev, history)


def _draw(rng, value) -> float:
    return float(value) if not isinstance(value, tuple) else float(rng.uniform(*value))


def _uniform_points(rng, region, shape) -> np.ndarray:
    xmin, ymin, xmax, ymax = region
    return rng.uniform((xmin, ymin), (xmax, ymax), size=(*np.atleast_1d(shape), 2))


def available_scenarios() -> list[str]:
    """Names of the shipped scenarios; those in a sub-folder are named ``folder/stem``."""
    return sorted(p.relative_to(SCENARIO_DIR).with_suffix("").as_posix() for p in _shipped())


def _shipped() -> list[Path]:
    return [*SCENARIO_DIR.glob("*.toml"), *SCENARIO_DIR.glob("*/*.toml")]


def curriculum() -> list[str]:
    """Names of the shipped training scenarios in stage order (held-out ones excluded)."""
    staged = [load_scenario(n) for n in available_scenarios()]
    return [s.name for s in sorted(staged, key=lambda s: s.stage or 0) if s.stage is not None]


#: Named suites of shipped scenarios (``xain-verify eval --suite NAME``), each the
#: held-out worlds of its folders (a name without a folder is a top-level file).
SUITES = {
    "heldout": ("heldout", ""),
    "heldout2": ("heldout2",),
}


def suite(name: str) -> list[Scenario]:
    """The scenarios of a named suite, in a fixed order.

    ``"heldout"``: the worlds in ``sim/scenarios/heldout/`` and ``heldout_plus``
    (the first held-out suite). ``"heldout2"``: the worlds in
    ``sim/scenarios/heldout2/``, a second suite frozen before any tuning of
    the generated-world training. Only scenarios with ``heldout = true`` count.

    Raises
    ------
    InputError
        For an unknown suite name.
    """
    if name not in SUITES:
        raise InputError(f"unknown suite {name!r}", fix=f"use one of {', '.join(SUITES)}")
    folders = SUITES[name]
    names = [n for n in available_scenarios() if n.rpartition("/")[0] in folders]
    return [s for s in map(load_scenario, names) if s.heldout]


#: Name prefix -> loader of the scenarios a name makes by code, not a file. The world
#: generator (``_generate.py``, imported with the package) registers ``"gen/"``.
SCENARIO_SOURCES: dict = {}


def load_scenario(name_or_path: str | os.PathLike[str] | Scenario) -> Scenario:
    """Load a scenario by shipped name (e.g. ``"stage1"``, ``"heldout/utrap"``) or from a TOML file.

    A name starting ``gen/`` is a generated world (``gen/pillars/17``) or a
    source of them (``gen/pillars``), see :mod:`._generate`; a file in a
    folder named ``gen`` is loaded by a path such as ``./gen/x.toml``.

    Raises
    ------
    InputError
        If the name is unknown or the file is malformed; the message names the
        file and the key.
    """
    if isinstance(name_or_path, Scenario) or callable(getattr(name_or_path, "sample", None)):
        return name_or_path  # a scenario, or a scenario source (_generate.WorldFamily)
    text = os.fspath(name_or_path)
    for prefix, loader in SCENARIO_SOURCES.items():  # worlds made by code: "gen/..."
        if text.startswith(prefix):
            return loader(text)
    if text in available_scenarios():
        path = SCENARIO_DIR / f"{text}.toml"
    else:
        path = resolve_data_file(text, folder=SCENARIO_DIR, kind="scenario")
    data, _ = read_toml(path, kind="scenario")
    return parse_scenario(data, path=path)


def parse_scenario(data: dict, *, path: str | os.PathLike[str]) -> Scenario:
    """The :class:`Scenario` of a scenario file's parsed TOML tables (``path`` names it in errors).

    Raises
    ------
    InputError
        Naming the file and the key, as for :func:`load_scenario`.
    """
    return _Parser(Path(path), data).parse()


def parse_scenario_data(data: dict, *, path: Path) -> Scenario:
    """A :class:`Scenario` from the tables of a scenario file, already parsed.

    For scenario data made by code (the world generator): every check of a
    file applies, and errors name ``path``.
    """
    return _Parser(path, data).parse()


class _Parser(TableReader):
    """Turns the TOML tables of a scenario file into a :class:`Scenario`, key by key."""

    def number(self, t, key, where, default=..., *, positive=False, minimum=None) -> float:
        if key not in t:
            if default is ...:
                raise self.error(where, f"missing key {key!r}")
            return default
        v = t[key]
        at = f"{where}.{key}" if where else key
        self.finite(v, at)
        if positive and v <= 0:
            raise self.error(at, "must be positive")
        if minimum is not None and v < minimum:
            raise self.error(at, f"must be at least {minimum}")
        return float(v)

    def element(self, array: list, i: int, at: str) -> float:
        """Item ``i`` of an array value, as a finite number."""
        v = array[i]
        self.finite(v, f"{at}[{i}]")
        return float(v)

    def finite(self, v, at: str) -> None:
        """Refuse anything but a finite number of magnitude at most ``MAX_EXTENT``."""
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(at, "expected a finite number")
        if abs(v) > MAX_EXTENT:
            raise self.error(
                at, f"{v:g} is out of range", fix=f"use a value within +-{MAX_EXTENT:g}"
            )

    def value(self, t, key, where, default=..., *, positive=False) -> float | Range:
        """A number or a ``[low, high]`` range."""
        v = t.get(key, default)
        if v is ...:
            raise self.error(where, f"missing key {key!r}")
        if isinstance(v, list):
            at = f"{where}.{key}"
            if len(v) != 2:
                raise self.error(at, "a range must be [low, high]")
            lo, hi = (self.element(v, i, at) for i in (0, 1))
            if lo > hi:
                raise self.error(at, "a range needs low <= high")
            if positive and lo <= 0:
                raise self.error(at, "must be positive")
            return (lo, hi)
        return self.number(t, key, where, default, positive=positive)

    def point(self, t, key, where, default=...) -> tuple[float, float]:
        v = t.get(key, default)
        at = f"{where}.{key}"
        if v is ...:
            raise self.error(where, f"missing key {key!r}")
        if not isinstance(v, list) or len(v) != 2:
            raise self.error(at, "expected [x, y]")
        return (self.element(v, 0, at), self.element(v, 1, at))

    def region(self, t, where, arena) -> tuple[float, float, float, float]:
        if "region" not in t:
            return arena
        v = t["region"]
        at = f"{where}.region"
        if not isinstance(v, list) or len(v) != 4:
            raise self.error(at, "expected [xmin, ymin, xmax, ymax]")
        r = tuple(self.element(v, i, at) for i in range(4))
        if r[0] >= r[2] or r[1] >= r[3]:
            raise self.error(at, "needs xmin < xmax and ymin < ymax")
        return r

    def parse(self) -> Scenario:
        """The scenario, table by table in file order of checking (the first error wins)."""
        d = self.table(
            self.data,
            "",
            {
                "name",
                "description",
                "stage",
                "heldout",
                "max_steps",
                "arena",
                "start",
                "goal",
                "obstacles",
                "random_obstacles",
                "pedestrians",
                "random_pedestrians",
            },
        )
        header = self._header(d)
        arena, boxes = self._arena(d)
        boxes, cylinders = self._obstacles(d, boxes)
        start = self._start(d, arena)
        goal = self._goal(d, arena)
        pedestrians = self._pedestrians(d)
        budget = {
            "obstacles": MAX_RANDOM_OBSTACLES,
            "pedestrians": MAX_PEDESTRIANS - len(pedestrians),
        }
        random_obstacles = self._random_obstacles(d, budget, arena)
        random_pedestrians = self._random_pedestrians(d, budget, arena)
        scenario = Scenario(
            **header,
            path=self.path,
            arena=arena,
            boxes=tuple(boxes),
            cylinders=tuple(cylinders),
            start=start,
            goal=goal,
            pedestrians=tuple(pedestrians),
            random_obstacles=tuple(random_obstacles),
            random_pedestrians=tuple(random_pedestrians),
        )
        # A start or goal that can never be placed is an error in the file, not at reset.
        rng = np.random.default_rng(0)
        b, c = scenario._arrays
        start_pose = scenario._sample_start(rng, b, c)
        scenario._sample_goal(rng, start_pose, b, c)
        return scenario

    def _header(self, d) -> dict:
        """``name``, ``description``, ``heldout``, ``stage`` and ``max_steps``."""
        name = d.get("name")
        if name is None:  # resolved only when needed: generated worlds name themselves
            name = self.path.stem
            if self.path.resolve().parent.parent == SCENARIO_DIR.resolve():  # shipped, in a folder
                name = f"{self.path.parent.name}/{self.path.stem}"
        if not isinstance(name, str) or not name:
            raise self.error("name", "expected a non-empty string")
        description = d.get("description", "")
        if not isinstance(description, str):
            raise self.error("description", "expected a string")
        heldout = d.get("heldout", False)
        if not isinstance(heldout, bool):
            raise self.error("heldout", "expected true or false")
        stage = d.get("stage")
        if stage is not None and (isinstance(stage, bool) or not isinstance(stage, int)):
            raise self.error("stage", "expected an integer")
        if heldout and stage is not None:
            raise self.error(
                "stage", "a held-out scenario cannot be a curriculum stage", fix="remove stage"
            )
        max_steps = d.get("max_steps", 500)
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise self.error("max_steps", "expected a positive integer")
        if max_steps > MAX_EPISODE_STEPS:
            raise self.error(
                "max_steps",
                f"{max_steps} steps is over the limit",
                fix=f"use at most {MAX_EPISODE_STEPS}",
            )
        return {
            "name": name,
            "description": description,
            "stage": stage,
            "heldout": heldout,
            "max_steps": max_steps,
        }

    def _arena(self, d) -> tuple[tuple, list]:
        """``[arena]``: its bounds and, unless ``walls = false``, its four walls."""
        if "arena" not in d:
            raise self.error("arena", "missing table [arena]")
        arena_t = self.table(d["arena"], "arena", {"size", "center", "walls"})
        w, h = self.point(arena_t, "size", "arena")
        if w <= 0 or h <= 0:
            raise self.error("arena.size", "must be positive")
        cx, cy = self.point(arena_t, "center", "arena", default=[0.0, 0.0])
        arena = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
        walls = arena_t.get("walls", True)
        if not isinstance(walls, bool):
            raise self.error("arena.walls", "expected true or false")

        boxes: list[Box] = []
        if walls:
            x0, y0, x1, y1 = arena
            t = _WALL
            boxes += [
                Box(cx, y0 - t / 2, w / 2 + t, t / 2),
                Box(cx, y1 + t / 2, w / 2 + t, t / 2),
                Box(x0 - t / 2, cy, t / 2, h / 2 + t),
                Box(x1 + t / 2, cy, t / 2, h / 2 + t),
            ]
        return arena, boxes

    def _obstacles(self, d, boxes) -> tuple[list, list]:
        """``[[obstacles]]`` (boxes, cylinders, walls), after the arena's walls."""
        boxes = list(boxes)
        cylinders: list[Cylinder] = []
        for i, o in enumerate(self.array(d, "obstacles", cap=MAX_OBSTACLES)):
            where = f"obstacles[{i}]"
            kind = self.kind(o, where, ("box", "cylinder", "wall"))
            if kind == "box":
                self.table(o, where, {"kind", "center", "size", "yaw"})
                x, y = self.point(o, "center", where)
                sx, sy = self.point(o, "size", where)
                if sx <= 0 or sy <= 0:
                    raise self.error(f"{where}.size", "must be positive")
                yaw = math.radians(self.number(o, "yaw", where, 0.0))
                boxes.append(Box(x, y, sx / 2, sy / 2, yaw))
            elif kind == "cylinder":
                self.table(o, where, {"kind", "center", "radius"})
                x, y = self.point(o, "center", where)
                cylinders.append(Cylinder(x, y, self.number(o, "radius", where, positive=True)))
            else:
                self.table(o, where, {"kind", "from", "to", "thickness"})
                a, b = self.point(o, "from", where), self.point(o, "to", where)
                if a == b:
                    raise self.error(f"{where}.to", "a wall needs two different end points")
                thick = self.number(o, "thickness", where, 0.1, positive=True)
                boxes.append(wall_box(a, b, thick))
        return boxes, cylinders

    def _start(self, d, arena) -> dict:
        """``[start]``: a position (fixed or a range) in the arena and a heading."""
        if "start" not in d:
            raise self.error("start", "missing table [start]")
        start_t = self.table(d["start"], "start", {"x", "y", "heading"})
        start = {
            "x": self.value(start_t, "x", "start"),
            "y": self.value(start_t, "y", "start"),
            "heading": self.value(start_t, "heading", "start", 0.0),
        }
        start["heading"] = _radians(start["heading"])
        for key in ("x", "y"):
            self.inside(start[key], arena, key, f"start.{key}")
        return start

    def _goal(self, d, arena) -> dict:
        """``[goal]``: a position in the arena, or a distance from the start."""
        if "goal" not in d:
            raise self.error("goal", "missing table [goal]")
        goal_t = self.table(d["goal"], "goal", {"x", "y", "distance"})
        if "distance" in goal_t:
            if "x" in goal_t or "y" in goal_t:
                raise self.error("goal", "give either x and y or distance, not both")
            goal = {"distance": self.value(goal_t, "distance", "goal", positive=True)}
        else:
            goal = {"x": self.value(goal_t, "x", "goal"), "y": self.value(goal_t, "y", "goal")}
            for key in ("x", "y"):
                self.inside(goal[key], arena, key, f"goal.{key}")
        return goal

    def _pedestrians(self, d) -> list:
        """``[[pedestrians]]``: fixed routes walked at a speed."""
        pedestrians = []
        for i, p in enumerate(self.array(d, "pedestrians", cap=MAX_PEDESTRIANS)):
            where = f"pedestrians[{i}]"
            self.table(p, where, {"route", "speed", "radius"})
            route = p.get("route")
            if not isinstance(route, list) or not route:
                raise self.error(f"{where}.route", "expected a list of [x, y] points")
            if len(route) > MAX_WAYPOINTS:
                raise self.error(
                    f"{where}.route",
                    f"{len(route)} points is over the limit",
                    fix=f"use at most {MAX_WAYPOINTS}",
                )
            pts = [self.point({"p": q}, "p", f"{where}.route[{k}]") for k, q in enumerate(route)]
            speed = self.number(p, "speed", where, minimum=0.0)
            self.speed_ok(speed, f"{where}.speed")
            radius = self.number(p, "radius", where, 0.25, positive=True)
            pedestrians.append({"route": pts, "speed": speed, "radius": radius})
        return pedestrians

    def _random_obstacles(self, d, budget, arena) -> list:
        """``[[random_obstacles]]``: groups drawn at each reset, within ``budget``."""
        random_obstacles = []
        for i, g in enumerate(self.array(d, "random_obstacles")):
            where = f"random_obstacles[{i}]"
            kind = self.kind(g, where, ("box", "cylinder"))
            size_key = "radius" if kind == "cylinder" else "size"
            self.table(g, where, {"kind", "count", size_key, "region"})
            size = _as_range(self.value(g, size_key, where, positive=True))
            random_obstacles.append(
                _RandomGroup(
                    kind,
                    self.count(g, where, budget, "obstacles"),
                    size,
                    self.region(g, where, arena),
                )
            )
        return random_obstacles

    def _random_pedestrians(self, d, budget, arena) -> list:
        """``[[random_pedestrians]]``: walkers drawn at each reset, within ``budget``."""
        random_pedestrians = []
        for i, g in enumerate(self.array(d, "random_pedestrians")):
            where = f"random_pedestrians[{i}]"
            self.table(g, where, {"count", "speed", "radius", "waypoints", "region"})
            speed = _as_range(self.value(g, "speed", where))
            if speed[0] < 0:
                raise self.error(f"{where}.speed", "must not be negative")
            self.speed_ok(speed[1], f"{where}.speed")
            waypoints = g.get("waypoints", 2)
            if isinstance(waypoints, bool) or not isinstance(waypoints, int) or waypoints < 1:
                raise self.error(f"{where}.waypoints", "expected a positive integer")
            if waypoints > MAX_WAYPOINTS:
                raise self.error(
                    f"{where}.waypoints",
                    f"{waypoints} waypoints is over the limit",
                    fix=f"use at most {MAX_WAYPOINTS}",
                )
            random_pedestrians.append(
                _RandomGroup(
                    "pedestrian",
                    self.count(g, where, budget, "pedestrians"),
                    _as_range(self.value(g, "radius", where, 0.25, positive=True)),
                    self.region(g, where, arena),
                    speed=speed,
                    waypoints=waypoints,
                )
            )
        return random_pedestrians

    def array(self, d, key, *, cap: int | None = None) -> list:
        v = d.get(key, [])
        if not isinstance(v, list):
            raise self.error(key, f"expected an array of tables ([[{key}]])")
        if cap is not None and len(v) > cap:
            raise self.error(key, f"{len(v)} entries is over the limit", fix=f"use at most {cap}")
        return v

    def kind(self, t, where, kinds) -> str:
        if not isinstance(t, dict):
            raise self.error(where, "expected a table")
        k = t.get("kind")
        if k not in kinds:
            raise self.error(f"{where}.kind", f"expected one of {', '.join(kinds)}")
        return k

    def count(self, t, where, budget: dict, what: str) -> int:
        """A group's ``count``; all groups of ``what`` together stay within ``budget[what]``."""
        n = t.get("count")
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise self.error(f"{where}.count", "expected a non-negative integer")
        if n > budget[what]:
            cap = MAX_PEDESTRIANS if what == "pedestrians" else MAX_RANDOM_OBSTACLES
            raise self.error(
                f"{where}.count",
                f"{n} random {what} is over the limit of {cap} {what} per scenario",
                fix=f"use at most {budget[what]} here",
            )
        budget[what] -= n
        return n

    def speed_ok(self, speed: float, where: str) -> None:
        if speed > ROBOT_MAX_SPEED:
            raise self.error(
                where,
                f"a pedestrian speed of {speed:g} m/s exceeds the robot's top speed "
                f"({ROBOT_MAX_SPEED:g} m/s)",
                fix=f"use at most {ROBOT_MAX_SPEED:g}",
            )

    def inside(self, value, arena, axis, where) -> None:
        lo, hi = (arena[0], arena[2]) if axis == "x" else (arena[1], arena[3])
        vals = value if isinstance(value, tuple) else (value,)
        if any(not lo <= v <= hi for v in vals):
            raise self.error(where, f"outside the arena ({lo:g} .. {hi:g})")


def _as_range(v) -> Range:
    return v if isinstance(v, tuple) else (v, v)


def _radians(v):
    return tuple(math.radians(x) for x in v) if isinstance(v, tuple) else math.radians(v)
