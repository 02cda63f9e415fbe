"""Hypothesis strategies that draw :class:`~._world.World` objects.

Every number in a world is drawn through hypothesis (no numpy randomness),
so hypothesis can shrink a failing world: lists of obstacles and pedestrians
shrink towards fewer elements, sizes and speeds towards their lower bounds,
and start and goal cells towards the first free ones. Start and goal are
always joined by a free path for a disc of radius
:data:`~._world.PATH_CLEARANCE` on a 0.1 m occupancy grid (static shapes
only; pedestrians move).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import reject
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument as _HypothesisInvalidArgument

from .._io import read_toml
from ..exceptions import InputError
from ..sim.scene import ROBOT_MAX_SPEED, SCENARIO_DIR, Scenario, load_scenario, point_clearance
from ._world import World, components, free_grid, has_free_path

__all__ = ["InvalidArgument", "scenario_worlds", "worlds"]

_PED_RADIUS = 0.25
_PED_START_CLEARANCE = (
    1.0  # a pedestrian's walk starts this far (plus its radius) from start and goal
)
_KEEP_CLEAR = 0.9  # drawn obstacles stay this far (plus their size) from start and goal


class InvalidArgument(InputError, _HypothesisInvalidArgument):
    """A strategy was called with bad arguments (hypothesis's error, and ours)."""


def _range(name, value, *, low=0.0, high=math.inf, integer=False) -> tuple:
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise InvalidArgument(f"{name} must be a (low, high) pair, got {value!r}") from None
    kinds = (int,) if integer else (int, float)
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, kinds) or not math.isfinite(v):
            raise InvalidArgument(f"{name} must hold finite numbers, got {value!r}")
    if not low <= lo <= hi <= high:
        raise InvalidArgument(f"{name} must satisfy {low} <= low <= high <= {high}, got {value!r}")
    return (lo, hi)


def _floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@dataclass(frozen=True)
class _Config:
    size: tuple
    obstacles: tuple
    pedestrians: tuple
    speed: tuple
    goal_distance: tuple
    max_steps: int


def worlds(
    *,
    size=(8.0, 8.0),
    obstacles=(0, 6),
    pedestrians=(0, 2),
    speed=(0.2, 0.8),
    goal_distance=(2.0, 6.0),
    max_steps: int = 300,
) -> st.SearchStrategy[World]:
    """Worlds in an empty walled arena: random boxes and pillars, pedestrians, start and goal.

    Parameters
    ----------
    size : (float, float)
        Arena width and height (m), centred on the origin.
    obstacles : (int, int)
        Least and most static obstacles (boxes of side 0.2-1.5 m at any yaw,
        or pillars of radius 0.1-0.5 m).
    pedestrians : (int, int)
        Least and most pedestrians, each walking a two-waypoint loop.
    speed : (float, float)
        Pedestrian speeds (m/s), at most the robot's top speed.
    goal_distance : (float, float)
        Straight-line distance from start to goal (m).
    max_steps : int
        The episode's step budget.

    Returns
    -------
    SearchStrategy of World

    Raises
    ------
    InvalidArgument
        For a malformed or out-of-range argument.

    Examples
    --------
    In a test, ``@given(world=worlds(obstacles=(1, 3)))``; here, the first world
    hypothesis finds with two pedestrians:

    >>> from hypothesis import find
    >>> from xain_verify.simtest.strategies import worlds
    >>> world = find(worlds(pedestrians=(0, 2)), lambda w: w.n_pedestrians == 2)
    >>> world.n_pedestrians, world.to_scenario().name
    (2, 'world')
    """
    w, h = _range("size", size, low=2.0, high=100.0)
    cfg = _Config(
        size=(float(w), float(h)),
        obstacles=_range("obstacles", obstacles, high=50, integer=True),
        pedestrians=_range("pedestrians", pedestrians, high=20, integer=True),
        speed=_range("speed", speed, high=ROBOT_MAX_SPEED),
        goal_distance=_range("goal_distance", goal_distance, low=0.5, high=math.hypot(w, h)),
        max_steps=_max_steps(max_steps),
    )
    return _generic_worlds(cfg)


def _max_steps(n) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100_000:
        raise InvalidArgument(f"max_steps must be an integer in 1..100000, got {n!r}")
    return n


def _obstacle(arena):
    xmin, ymin, xmax, ymax = arena
    centre = st.tuples(_floats(xmin, xmax), _floats(ymin, ymax))
    cylinder = st.builds(
        lambda c, r: {"kind": "cylinder", "center": list(c), "radius": r}, centre, _floats(0.1, 0.5)
    )
    box = st.builds(
        lambda c, sx, sy, yaw: {"kind": "box", "center": list(c), "size": [sx, sy], "yaw": yaw},
        centre,
        _floats(0.2, 1.5),
        _floats(0.2, 1.5),
        _floats(-90.0, 90.0),
    )
    return st.one_of(cylinder, box)


def _shape_rows(obstacles) -> tuple[np.ndarray, np.ndarray]:
    """The backends' arrays for drawn box and cylinder tables (the scenario parser's rule)."""
    boxes = [
        [*o["center"], o["size"][0] / 2, o["size"][1] / 2, math.radians(o["yaw"])]
        for o in obstacles
        if o["kind"] == "box"
    ]
    circles = [[*o["center"], o["radius"]] for o in obstacles if o["kind"] == "cylinder"]
    return np.array(boxes, float).reshape(-1, 5), np.array(circles, float).reshape(-1, 3)


@st.composite
def _generic_worlds(draw, cfg: _Config) -> World:
    w, h = cfg.size
    arena = (-w / 2, -h / 2, w / 2, h / 2)
    obstacles = draw(
        st.lists(_obstacle(arena), min_size=cfg.obstacles[0], max_size=cfg.obstacles[1])
    )
    boxes, circles = _shape_rows(obstacles)
    free, centres = free_grid(arena, boxes, circles)
    labels = components(free)
    cells = np.flatnonzero(free)
    if not len(cells):
        reject()  # rare: no free start, goal or walk
    start = centres.reshape(-1, 2)[cells[draw(st.integers(0, len(cells) - 1), label="start")]]
    same = cells[labels.ravel()[cells] == _label_at(labels, centres, start)]
    d = np.hypot(*(centres.reshape(-1, 2)[same] - start).T)
    lo, hi = cfg.goal_distance
    goals = same[(d >= lo) & (d <= hi)]
    if not len(goals):
        reject()  # rare: no free start, goal or walk
    goal = centres.reshape(-1, 2)[goals[draw(st.integers(0, len(goals) - 1), label="goal")]]
    heading = draw(_floats(-180.0, 180.0), label="heading")
    peds = _draw_pedestrians(draw, cfg, centres.reshape(-1, 2)[cells], start, goal)
    return World(
        {
            "name": "world",
            "description": "drawn by xain_verify.simtest.strategies.worlds",
            "max_steps": cfg.max_steps,
            "arena": {"size": [float(w), float(h)]},
            "start": {"x": float(start[0]), "y": float(start[1]), "heading": heading},
            "goal": {"x": float(goal[0]), "y": float(goal[1])},
            "obstacles": obstacles,
            "pedestrians": peds,
        }
    )


def _label_at(labels, centres, point) -> int:
    flat = labels.ravel()
    d = np.hypot(*(centres.reshape(-1, 2) - point).T)
    return int(flat[int(np.argmin(d))])


def _draw_pedestrians(draw, cfg, free_points, start, goal) -> list:
    """Pedestrians walking between free cells, their walk starting clear of start and goal."""
    away = (
        np.minimum(np.hypot(*(free_points - start).T), np.hypot(*(free_points - goal).T))
        > _PED_RADIUS + _PED_START_CLEARANCE
    )
    firsts = free_points[away]
    n = draw(st.integers(*cfg.pedestrians), label="pedestrians")
    if n and not len(firsts):
        reject()  # rare: no free start, goal or walk
    peds = []
    for _ in range(n):
        a = firsts[draw(st.integers(0, len(firsts) - 1))]
        b = free_points[draw(st.integers(0, len(free_points) - 1))]
        v = draw(_floats(*cfg.speed))
        peds.append({"route": [a.tolist(), b.tolist()], "speed": v, "radius": _PED_RADIUS})
    return peds


def scenario_worlds(scenario="utrap", *, max_steps: int | None = None) -> st.SearchStrategy[World]:
    """Worlds of a scenario file, its random parts drawn through hypothesis.

    The fixed obstacles and pedestrians are kept as written. Every ``[low,
    high]`` range of the start and the goal is drawn in its range; each
    ``[[random_obstacles]]`` and ``[[random_pedestrians]]`` group gives between
    0 and ``count`` elements in its region, so a failing world shrinks to the
    fixed part of the scenario plus what the failure needs. Drawn obstacles
    that come within 0.9 m (plus their size) of the start or the goal are
    left out, as the scenario sampler leaves them out; worlds whose start and
    goal are not joined by a free path are rejected.

    Parameters
    ----------
    scenario : str, path or Scenario
        A shipped scenario name (``"heldout/utrap"``, ``"stage3"``) or a TOML file.
    max_steps : int, optional
        Override the scenario's step limit.

    Raises
    ------
    InvalidArgument
        If the scenario cannot be loaded or ``max_steps`` is bad.
    """
    try:
        sc = load_scenario(_shipped(scenario))
    except InputError as exc:
        raise InvalidArgument(str(exc)) from None
    if sc.path is None:
        raise InvalidArgument("scenario_worlds needs a scenario read from a file")
    raw, _ = read_toml(sc.path, kind="scenario")
    steps = sc.max_steps if max_steps is None else _max_steps(max_steps)
    return _scenario_worlds(sc, raw, steps)


def _shipped(name):
    """``"heldout/utrap"`` and ``"utrap"`` name shipped files in the scenario folder's subfolders."""
    if isinstance(name, str) and not name.endswith(".toml"):
        for candidate in (SCENARIO_DIR / f"{name}.toml", *SCENARIO_DIR.glob(f"*/{name}.toml")):
            if candidate.is_file():
                return candidate
    return name


def _value(draw, v):
    return draw(_floats(*v)) if isinstance(v, list) else float(v)


@st.composite
def _scenario_worlds(draw, sc: Scenario, raw: dict, max_steps: int) -> World:
    s = raw["start"]
    start = {k: _value(draw, s[k]) for k in ("x", "y")}
    start["heading"] = _value(draw, s.get("heading", 0.0))
    g = raw["goal"]
    if "distance" in g:
        d, a = _value(draw, g["distance"]), draw(_floats(-180.0, 180.0))
        goal = {
            "x": start["x"] + d * math.cos(math.radians(a)),
            "y": start["y"] + d * math.sin(math.radians(a)),
        }
    else:
        goal = {k: _value(draw, g[k]) for k in ("x", "y")}
    keep = np.array([[start["x"], start["y"]], [goal["x"], goal["y"]]])

    obstacles = [dict(o) for o in raw.get("obstacles", [])]
    for group in sc.random_obstacles:
        xmin, ymin, xmax, ymax = group.region
        for _ in range(draw(st.integers(0, group.count))):
            c = [draw(_floats(xmin, xmax)), draw(_floats(ymin, ymax))]
            if group.kind == "cylinder":
                r = draw(_floats(*group.size))
                o, reach = {"kind": "cylinder", "center": c, "radius": r}, r
            else:
                sx, sy = draw(_floats(*group.size)), draw(_floats(*group.size))
                yaw = draw(_floats(-180.0, 180.0))
                o = {"kind": "box", "center": c, "size": [sx, sy], "yaw": yaw}
                reach = math.hypot(sx, sy) / 2
            if np.hypot(*(keep - c).T).min() > reach + _KEEP_CLEAR:
                obstacles.append(o)

    pedestrians = [dict(p) for p in raw.get("pedestrians", [])]
    boxes, circles = sc._arrays
    extra_b, extra_c = _shape_rows([o for o in obstacles if o.get("kind") in ("box", "cylinder")])
    all_b, all_c = np.vstack([boxes, extra_b]), np.vstack([circles, extra_c])
    for group in sc.random_pedestrians:
        xmin, ymin, xmax, ymax = group.region
        for _ in range(draw(st.integers(0, group.count))):
            v, r = draw(_floats(*group.speed)), draw(_floats(*group.size))
            route = [
                [draw(_floats(xmin, xmax)), draw(_floats(ymin, ymax))]
                for _ in range(group.waypoints)
            ]
            clear = point_clearance(np.array(route), all_b, all_c) > r + 0.2
            far = np.hypot(*(keep - route[0]).T).min() > r + _PED_START_CLEARANCE
            if clear.all() and far:
                pedestrians.append({"route": route, "speed": v, "radius": r})

    data = {k: v for k, v in raw.items() if k not in ("random_obstacles", "random_pedestrians")}
    data.pop("stage", None)
    data.update(
        name=f"{sc.path.stem}_world",  # a file-name-safe name (eval --plot names files by it)
        description=f"drawn from scenario {sc.name} by xain_verify.simtest.strategies",
        max_steps=max_steps,
        start=start,
        goal=goal,
        obstacles=obstacles,
        pedestrians=pedestrians,
    )
    world = World(data)
    try:
        parsed = world.to_scenario()
    except InputError:  # a start or goal inside an obstacle
        reject()
    if not has_free_path(parsed, keep[0], keep[1]):
        reject()
    return world
