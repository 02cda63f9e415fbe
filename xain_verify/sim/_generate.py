"""Procedurally generated CrowdNav worlds for training, reproducible from (family, seed).

A generated world is ordinary scenario data: the generator writes the tables
a scenario file would hold (``[arena]``, ``[start]``, ``[goal]``,
``[[obstacles]]``, ``[[pedestrians]]``) and hands them to the scenario
parser, so every cap and validity check of a scenario file applies to it.
Then it checks that the goal is reachable (:func:`~xain_verify.sim._grid.free_path`
with the robot's half width plus 3 cm, the held-out suites' rule); a world
that fails either check is discarded and the next attempt of the same seed
is drawn, so an unreachable world is never produced. After
``MAX_ATTEMPTS`` failures (only possible with user parameters that block
every world) generation is an :class:`~xain_verify.exceptions.InputError`.

Names
-----
``gen/FAMILY/SEED`` names one world; ``gen/FAMILY/SEED/KEY=VALUE,...`` fixes
some of its parameters (the others are drawn from the seed as usual), e.g.
``gen/pillars/17/radius=0.06,gap=0.7``. ``gen/FAMILY`` (optionally with
parameters, ``gen/pillars/gap=0.7``) is a *source*: at every reset it draws a
world seed with the env's ``np_random`` and generates that world, so
``reset(seed=s)`` is reproducible and successive resets see new worlds.
Everywhere a scenario is accepted (``gymnasium.make(..., scenario=...)``,
``xain-verify eval --scenario``, a training curriculum) these names work.

Families (canonical frame: start in the west, goal in the east; each world
is then mapped by one of the eight symmetries of the square, drawn from the
seed, so that corridors run either way and goals lie in every direction):

``pillars``
    A field of cylinders on a square or staggered lattice, with jitter and
    missing sites, between a west and an east bay. Thin posts
    (radius 0.05-0.1 m) in half the worlds.
``corridor``
    Parallel shelves leaving aisles between two bays; some aisles are closed
    at one end (dead-end aisles); walkers down some aisles.
``doorway``
    One or two walls across the arena, each with one or two doors; a walker
    through a door and walkers crossing.
``deadend``
    A U-trap (variant 0), a V funnel (1, its neck open or closed) or a
    pocket (2, an L of walls) opening towards the robot, the goal behind it.
``crowd``
    Walkers crossing the start-goal line and walking head-on, in an open
    hall (variant 0) or a corridor 2-4 m wide (1), with a little clutter.
``mix``
    One of pillars, corridor, doorway or deadend, overlaid with walkers
    (crossing and oncoming) and extra posts in its free space.

Every parameter has a range it is drawn from and a wider range a user may
fix it in (:data:`FAMILIES`; ``sim/scenarios/README.md`` lists them).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._limits import MAX_SEED
from ..exceptions import InputError
from ._grid import ROBOT_INFLATE, connected
from ._scenario import SCENARIO_SOURCES, parse_scenario_data

__all__ = [
    "FAMILIES",
    "GEN_PREFIX",
    "MAX_ATTEMPTS",
    "WorldFamily",
    "generate_world",
    "is_generated_name",
    "load_generated",
]

#: Scenario names starting with this are generated worlds, never files.
GEN_PREFIX = "gen/"
#: Attempts of one seed before generation gives up (each a fresh sub-seed).
MAX_ATTEMPTS = 20
#: The free-path check's grid (m): 10 cm keeps a world under a few ms; the
#: bound is conservative (``_grid``), so a passed world is reachable.
CHECK_RESOLUTION = 0.1
_MAX_STEPS = 500
_WALKER_RADIUS = (0.2, 0.3)
#: A start this far from every shape fits the footprint at any heading (its half
#: diagonal, 0.34 m, plus the parser's 0.1 m start clearance); the goal keeps the
#: parser's goal clearance plus 5 cm.
_START_REACH = math.hypot(0.51, 0.43) / 2 + 0.1
_GOAL_REACH = 0.43 / 2 + 0.1


@dataclass(frozen=True)
class Param:
    """One family parameter: drawn uniformly from ``draw``; a user may fix it within ``allowed``."""

    draw: tuple[float, float]
    allowed: tuple[float, float]
    integer: bool = False
    doc: str = ""


def _p(lo, hi, alo=None, ahi=None, *, integer=False, doc=""):
    return Param((lo, hi), (lo if alo is None else alo, hi if ahi is None else ahi), integer, doc)


_SIZE = {
    "width": _p(8.0, 14.0, 6.0, 20.0, doc="arena width along the start-goal axis (m)"),
    "height": _p(6.0, 12.0, 5.0, 20.0, doc="arena height across it (m)"),
}
_WALKERS = {
    "walkers": _p(0, 3, 0, 12, integer=True, doc="pedestrians"),
    "speed": _p(0.3, 0.9, 0.0, 1.0, doc="walking speed (m/s)"),
}

#: Family name -> its parameters (name -> :class:`Param`).
FAMILIES: dict[str, dict[str, Param]] = {
    "pillars": {
        **_SIZE,
        "radius": _p(0.05, 0.35, 0.03, 0.6, doc="pillar radius (m); thin posts in half the worlds"),
        "gap": _p(0.65, 1.6, 0.5, 3.0, doc="clear gap between neighbouring pillars (m)"),
        "jitter": _p(
            0.0, 0.3, 0.0, 0.5, doc="random offset of each pillar, as a fraction of the gap"
        ),
        "fill": _p(0.6, 1.0, 0.1, 1.0, doc="fraction of lattice sites with a pillar"),
        "stagger": _p(0, 1, 0, 1, integer=True, doc="1: staggered rows, 0: square lattice"),
    },
    "corridor": {
        **_SIZE,
        "aisle": _p(0.9, 1.8, 0.7, 3.0, doc="aisle width (m)"),
        "shelf": _p(0.3, 1.0, 0.1, 2.0, doc="shelf depth across the aisles (m)"),
        "length": _p(0.4, 0.7, 0.2, 0.8, doc="shelf length as a fraction of the arena width"),
        "closed": _p(0.0, 0.5, 0.0, 0.9, doc="fraction of aisles closed at one end"),
        **_WALKERS,
    },
    "doorway": {
        **_SIZE,
        "door": _p(0.8, 1.6, 0.6, 3.0, doc="door width (m)"),
        "walls": _p(1, 2, 1, 2, integer=True, doc="walls across the arena"),
        "doors": _p(1, 2, 1, 3, integer=True, doc="doors per wall"),
        "thickness": _p(0.1, 0.3, 0.05, 0.6, doc="wall thickness (m)"),
        **_WALKERS,
    },
    "deadend": {
        **_SIZE,
        "variant": _p(0, 2, 0, 2, integer=True, doc="0: U-trap, 1: V funnel, 2: pocket"),
        "depth": _p(1.5, 4.0, 0.8, 6.0, doc="depth of the trap (m)"),
        "mouth": _p(1.2, 4.5, 0.9, 8.0, doc="width of its opening (m)"),
        "neck": _p(0.0, 1.2, 0.0, 2.0, doc="funnel: width of the neck (m); under 0.5 m closed"),
        "inside": _p(
            -0.5, 1.0, -1.0, 1.0, doc="start position: 1 = 2.5 m before the mouth, -1 = deep inside"
        ),
        **_WALKERS,
    },
    "crowd": {
        **_SIZE,
        "variant": _p(0, 1, 0, 1, integer=True, doc="0: open hall, 1: corridor"),
        "corridor": _p(2.0, 4.0, 1.5, 8.0, doc="corridor width (m), variant 1"),
        "crossing": _p(1, 6, 0, 20, integer=True, doc="walkers crossing the start-goal line"),
        "oncoming": _p(1, 4, 0, 20, integer=True, doc="walkers walking head-on"),
        "speed": _p(0.3, 0.9, 0.0, 1.0, doc="walking speed (m/s)"),
        "clutter": _p(0, 4, 0, 20, integer=True, doc="pillars and boxes"),
    },
    "mix": {
        "base": _p(0, 3, 0, 3, integer=True, doc="0: pillars, 1: corridor, 2: doorway, 3: deadend"),
        "walkers": _p(1, 4, 0, 12, integer=True, doc="crossing and oncoming pedestrians"),
        "speed": _p(0.3, 0.9, 0.0, 1.0, doc="walking speed (m/s)"),
        "posts": _p(0, 8, 0, 40, integer=True, doc="extra posts in the free space"),
    },
}
_MIX_BASES = ("pillars", "corridor", "doorway", "deadend")


def parameter_table() -> str:
    """The families' parameters as a Markdown table (``sim/scenarios/README.md`` holds it)."""
    rows = [
        "| family | parameter | drawn from | may be fixed in | meaning |",
        "|---|---|---|---|---|",
    ]
    for family, table in FAMILIES.items():
        for key, p in table.items():
            kind = " (integer)" if p.integer else ""
            rows.append(
                f"| `{family}` | `{key}` | {p.draw[0]:g}..{p.draw[1]:g} | "
                f"{p.allowed[0]:g}..{p.allowed[1]:g}{kind} | {p.doc} |"
            )
    return "\n".join(rows)


def is_generated_name(text: str) -> bool:
    """Whether ``text`` names a generated world or source (``gen/...``)."""
    return isinstance(text, str) and text.startswith(GEN_PREFIX)


# -- names --------------------------------------------------------------------------------------


def _parse_name(text: str) -> tuple[str, int | None, dict]:
    """``gen/FAMILY[/SEED][/KEY=VALUE,...]`` -> family, seed (None: a source), parameters."""
    parts = text[len(GEN_PREFIX) :].split("/")
    family = parts[0]
    if family not in FAMILIES:
        raise InputError(
            f"unknown world family {family!r}",
            path=text,
            fix=f"use one of {', '.join(FAMILIES)}",
        )
    rest = parts[1:]
    seed = None
    if rest and "=" not in rest[0]:
        seed = _check_seed(rest.pop(0), text)
    params = {}
    if rest:
        if len(rest) > 1 or not rest[0]:
            raise InputError(
                "expected gen/FAMILY[/SEED][/KEY=VALUE,...]",
                path=text,
                fix="write the parameters as one list, e.g. gen/pillars/17/gap=0.8,radius=0.1",
            )
        for item in rest[0].split(","):
            key, eq, value = item.partition("=")
            if not eq:
                raise InputError(f"expected KEY=VALUE, got {item!r}", path=text)
            try:
                params[key] = float(value)
            except ValueError:
                raise InputError(
                    f"expected a number, got {value!r}", path=text, where=key
                ) from None
    return family, seed, _check_params(family, params, text)


def _check_seed(seed, where: str) -> int:
    text = str(seed)
    if isinstance(seed, bool) or not (isinstance(seed, int) or text.isdigit()):
        raise InputError(
            f"expected a world seed (an integer in 0..{MAX_SEED}), got {text!r}", path=where
        )
    value = int(text)
    if not 0 <= value <= MAX_SEED:
        raise InputError(f"seed {value} is out of range", path=where, fix=f"use 0..{MAX_SEED}")
    return value


def _check_params(family: str, params: dict, where: str) -> dict:
    table = FAMILIES[family]
    out = {}
    for key, value in params.items():
        if key not in table:
            raise InputError(
                f"unknown parameter {key!r} of family {family!r}",
                path=where,
                fix=f"use one of {', '.join(table)}",
            )
        p = table[key]
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise InputError("expected a finite number", path=where, where=key)
        lo, hi = p.allowed
        if p.integer and value != int(value):
            raise InputError(f"expected an integer, got {value:g}", path=where, where=key)
        if not lo <= value <= hi:
            raise InputError(
                f"{value:g} is out of range", path=where, where=key, fix=f"use {lo:g}..{hi:g}"
            )
        out[key] = int(value) if p.integer else float(value)
    return out


def _canonical_name(family: str, seed: int | None, params: dict) -> str:
    name = GEN_PREFIX + family + ("" if seed is None else f"/{seed}")
    if params:
        name += "/" + ",".join(f"{k}={params[k]:g}" for k in sorted(params))
    return name


# -- the public entry points ----------------------------------------------------------------------


def generate_world(family: str, seed: int, **params):
    """The world ``(family, seed)``, a :class:`~xain_verify.sim.Scenario`.

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.
    seed : int
        World seed, ``0..2**32 - 1``. The same family, seed and parameters
        give the same world on every machine (numpy's ``SeedSequence``).
    **params
        Parameters to fix (see :data:`FAMILIES`); the others are drawn from the seed.

    Raises
    ------
    InputError
        For an unknown family or parameter, a value or seed out of range, or
        when no attempt gives a reachable world.

    Examples
    --------
    >>> w = generate_world("pillars", 17, radius=0.06)
    >>> w.name, w.stage, w.heldout
    ('gen/pillars/17/radius=0.06', None, False)
    >>> generate_world("pillars", 17, radius=0.06).boxes == w.boxes
    True
    """
    where = _canonical_name(family, None, {})
    if family not in FAMILIES:
        raise InputError(
            f"unknown world family {family!r}", path=where, fix=f"use one of {', '.join(FAMILIES)}"
        )
    params = _check_params(family, params, where)
    seed = _check_seed(seed, where)
    return _generate(family, seed, params)


def load_generated(text: str):
    """The world or the source a ``gen/...`` name stands for (see the module docstring)."""
    family, seed, params = _parse_name(text)
    if seed is None:
        return WorldFamily(family, **params)
    return _generate(family, seed, params)


class WorldFamily:
    """A scenario source: a new generated world of ``family`` at every reset.

    It has a scenario's attributes (``name``, ``description``, ``path``,
    ``stage``, ``heldout``, ``max_steps``, ``arena``) and its
    ``sample(rng) -> Layout``: the world seed is drawn with ``rng`` (the env's
    ``np_random``), then the world samples its layout with the same ``rng``.
    ``arena`` is the largest arena the family can produce (for pictures);
    each layout carries its own walls.

    Examples
    --------
    >>> import numpy as np
    >>> src = WorldFamily("doorway", walls=1)
    >>> a = src.sample(np.random.default_rng(3))
    >>> b = src.sample(np.random.default_rng(3))
    >>> bool(np.array_equal(a.boxes, b.boxes))
    True
    """

    path = None
    stage = None
    heldout = False
    max_steps = _MAX_STEPS

    def __init__(self, family: str, **params) -> None:
        where = _canonical_name(family, None, {})
        if family not in FAMILIES:
            raise InputError(
                f"unknown world family {family!r}",
                path=where,
                fix=f"use one of {', '.join(FAMILIES)}",
            )
        self.family = family
        self.params = _check_params(family, params, where)
        self.name = _canonical_name(family, None, self.params)
        self.description = f"a new generated {family} world at every reset"
        half = _SIZE["width"].allowed[1] / 2
        self.arena = (-half, -half, half, half)

    def world(self, seed: int):
        """The world of ``seed`` (what :meth:`sample` draws for that seed)."""
        return _generate(self.family, seed, self.params)

    def sample(self, rng: np.random.Generator):
        seed = int(rng.integers(0, MAX_SEED, endpoint=True))
        return self.world(seed).sample(rng)

    def __repr__(self) -> str:
        return f"WorldFamily({self.name!r})"


# -- generation ---------------------------------------------------------------------------------


def _generate(family: str, seed: int, params: dict):
    name = _canonical_name(family, seed, params)
    last = None
    for attempt in range(MAX_ATTEMPTS):
        rng = np.random.default_rng([zlib.crc32(family.encode()), seed, attempt])
        values = _draw_params(family, params, rng)
        data = _BUILDERS[family](_World(rng), values)
        data.update(name=name, description=_describe(family, values), max_steps=_MAX_STEPS)
        last = _clear_ends(data)
        if last:  # refused before the parser's 200 placement tries
            continue
        try:
            world = parse_scenario_data(data, path=Path(name))
        except InputError as exc:  # a start or goal the world's obstacles cover
            last = exc.problem
            continue
        boxes, circles = world._arrays
        ends = ((data["start"]["x"], data["start"]["y"]), (data["goal"]["x"], data["goal"]["y"]))
        if connected(
            boxes, circles, world.arena, *ends, inflate=ROBOT_INFLATE, res=CHECK_RESOLUTION
        ):
            return world
        last = "the goal is not reachable from the start"
    raise InputError(
        f"no valid world in {MAX_ATTEMPTS} attempts (last: {last})",
        path=name,
        fix="use another seed or relax the fixed parameters",
    )


def _clear_ends(data: dict) -> str:
    """Why the start or the goal of ``data`` is too close to a shape ("" if neither is)."""
    from ._scene import point_clearance

    obstacles = data["obstacles"]
    circles = np.array(
        [[*o["center"], o["radius"]] for o in obstacles if o["kind"] == "cylinder"], float
    ).reshape(-1, 3)
    boxes = _boxes_of(obstacles)
    start, goal = data["start"], data["goal"]
    gaps = point_clearance([[start["x"], start["y"]], [goal["x"], goal["y"]]], boxes, circles)
    if gaps[0] <= _START_REACH:
        return "the start is next to an obstacle"
    if gaps[1] <= _GOAL_REACH:
        return "the goal is next to an obstacle"
    for p in data["pedestrians"]:  # the parser keeps the start and the goal off walkers
        first = p["route"][0]
        if (
            min(
                math.dist(first, (start["x"], start["y"])), math.dist(first, (goal["x"], goal["y"]))
            )
            <= 1.0
        ):
            return "a walker starts next to the start or the goal"
    return ""


def _draw_params(family: str, fixed: dict, rng) -> dict:
    values = {}
    for key, p in FAMILIES[family].items():
        lo, hi = p.draw
        v = int(rng.integers(lo, hi, endpoint=True)) if p.integer else float(rng.uniform(lo, hi))
        values[key] = fixed.get(key, v)
    if family == "pillars" and "radius" not in fixed and rng.random() < 0.5:
        values["radius"] = float(rng.uniform(0.05, 0.1))  # thin posts in half the worlds
    return values


def _describe(family: str, values: dict) -> str:
    return f"generated {family}: " + ", ".join(
        f"{k} {v:g}" for k, v in values.items() if k not in ("width", "height")
    )


class _World:
    """The scenario data under construction, in the canonical frame (start west, goal east)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.obstacles: list[dict] = []
        self.walkers: list[dict] = []

    def cylinder(self, x, y, r) -> None:
        self.obstacles.append({"kind": "cylinder", "center": [x, y], "radius": r})

    def box(self, x, y, sx, sy, yaw=0.0) -> None:
        self.obstacles.append({"kind": "box", "center": [x, y], "size": [sx, sy], "yaw": yaw})

    def wall(self, a, b, thickness=0.15) -> None:
        self.obstacles.append(
            {"kind": "wall", "from": list(a), "to": list(b), "thickness": thickness}
        )

    def walker(self, route, speed) -> None:
        r = float(self.rng.uniform(*_WALKER_RADIUS))
        self.walkers.append({"route": [list(p) for p in route], "speed": speed, "radius": r})

    def data(self, w, h, start, goal, spread=60.0) -> dict:
        """The scenario tables, mapped by a symmetry of the square drawn from the seed."""
        flip_x, flip_y, transpose = (bool(b) for b in self.rng.integers(0, 2, size=3))

        def pt(p):
            x, y = float(p[0]), float(p[1])
            x, y = (-x if flip_x else x), (-y if flip_y else y)
            return [round(y, 4), round(x, 4)] if transpose else [round(x, 4), round(y, 4)]

        def angle(a):  # degrees, mapped like a direction
            x, y = math.cos(math.radians(a)), math.sin(math.radians(a))
            q = pt((x, y))
            return math.degrees(math.atan2(q[1], q[0]))

        heading = float(math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0])))
        h0 = angle(heading)
        obstacles = []
        for o in self.obstacles:
            o = dict(o)
            if o["kind"] == "wall":
                o["from"], o["to"] = pt(o["from"]), pt(o["to"])
            else:
                o["center"] = pt(o["center"])
            if o["kind"] == "box":
                o["yaw"] = round(angle(o["yaw"]), 4)
            obstacles.append(o)
        walkers = [{**p, "route": [pt(q) for q in p["route"]]} for p in self.walkers]
        sx, sy = pt(start)
        gx, gy = pt(goal)
        return {
            "arena": {"size": [h, w] if transpose else [w, h]},
            "start": {"x": sx, "y": sy, "heading": [h0 - spread, h0 + spread]},
            "goal": {"x": gx, "y": gy},
            "obstacles": obstacles,
            "pedestrians": walkers,
        }


def _bays(rng, w, h, margin=1.0):
    """A start in the west bay and a goal in the east bay."""
    ys = rng.uniform(-h / 2 + margin, h / 2 - margin, size=2)
    return (-w / 2 + margin, float(ys[0])), (w / 2 - margin, float(ys[1]))


def _crossers(world: _World, n, speed, x_range, h, *, start, goal):
    """``n`` walkers crossing the arena (routes across the start-goal axis)."""
    rng = world.rng
    for _ in range(n):
        x = float(rng.uniform(*x_range))
        y0, y1 = -h / 2 + 0.6, h / 2 - 0.6
        if rng.random() < 0.5:
            y0, y1 = y1, y0
        first = (x, y0)
        if min(math.dist(first, start), math.dist(first, goal)) > 1.5:
            world.walker([first, (x, y1)], speed)


def _oncoming(world: _World, n, speed, w, h, *, start, goal, y_span=None):
    """``n`` walkers from the goal's side towards the start's side and back."""
    rng = world.rng
    lo, hi = y_span or (-h / 2 + 0.6, h / 2 - 0.6)
    for _ in range(n):
        ya, yb = rng.uniform(lo, hi, size=2)
        first = (float(rng.uniform(w / 4, w / 2 - 0.6)), float(ya))
        last = (float(rng.uniform(-w / 2 + 0.6, -w / 4)), float(yb))
        if min(math.dist(first, start), math.dist(first, goal)) > 1.5:
            world.walker([first, last], speed)


def _pillars(world: _World, v: dict) -> dict:
    rng, w, h = world.rng, v["width"], v["height"]
    start, goal = _bays(rng, w, h)
    r, gap = v["radius"], v["gap"]
    pitch = 2 * r + gap
    row_pitch = pitch * (math.sqrt(3) / 2 if v["stagger"] else 1.0)
    x0, x1 = -w / 2 + 2.0, w / 2 - 2.0
    ys = np.arange(-h / 2 + gap / 2 + r, h / 2 - r, row_pitch)
    xs = np.arange(x0, x1 + 1e-9, pitch)
    x = xs[None, :] + np.where(np.arange(len(ys)) % 2 == 1, pitch / 2 * v["stagger"], 0.0)[:, None]
    y = np.broadcast_to(ys[:, None], x.shape)
    keep = rng.random(x.shape) <= v["fill"]
    dx, dy = rng.uniform(-1, 1, size=(2, *x.shape)) * v["jitter"] * gap / 2
    px, py = np.round(x + dx, 4)[keep].tolist(), np.round(y + dy, 4)[keep].tolist()
    for cx, cy in zip(px, py, strict=True):
        world.cylinder(cx, cy, round(r, 4))
    return world.data(w, h, start, goal)


def _corridor(world: _World, v: dict) -> dict:
    rng, w, h = world.rng, v["width"], v["height"]
    start, goal = _bays(rng, w, h)
    length = v["length"] * w
    aisle, shelf = v["aisle"], v["shelf"]
    pitch = aisle + shelf
    n_shelves = max(1, int((h - aisle) // pitch))
    y_first = -(n_shelves - 1) * pitch / 2
    x_mid = float(rng.uniform(-0.1, 0.1) * w)
    aisles = []
    for i in range(n_shelves):
        y = y_first + i * pitch
        world.box(round(x_mid, 4), round(y, 4), round(length, 4), round(shelf, 4))
        if i:
            aisles.append(y - pitch / 2)
    for y in aisles:
        if rng.random() < v["closed"]:  # a dead-end aisle: closed at its east or west end
            end = x_mid + (length / 2 - shelf / 4) * (1 if rng.random() < 0.5 else -1)
            world.box(round(end, 4), round(y, 4), round(shelf / 2, 4), round(aisle + 0.02, 4))
    for y in rng.permutation(aisles)[: v["walkers"]]:
        a, b = (x_mid + length / 2 - 0.3, float(y)), (x_mid - length / 2 + 0.3, float(y))
        if min(math.dist(a, start), math.dist(a, goal)) > 1.5:
            world.walker([a, b], v["speed"])
    return world.data(w, h, start, goal)


def _doorway(world: _World, v: dict) -> dict:
    rng, w, h = world.rng, v["width"], v["height"]
    start, goal = _bays(rng, w, h)
    n_walls = v["walls"]
    xs = [0.0] if n_walls == 1 else [-w / 6, w / 6]
    door, t = v["door"], v["thickness"]
    for x in xs:
        x = x + float(rng.uniform(-0.05, 0.05) * w)
        centres = np.sort(rng.uniform(-h / 2 + door / 2 + 0.2, h / 2 - door / 2 - 0.2, v["doors"]))
        edges = [-h / 2 - 0.1]
        for c in centres:
            lo, hi = c - door / 2, c + door / 2
            if lo > edges[-1]:
                edges += [lo, hi]
            else:  # overlapping doors merge
                edges[-1] = max(edges[-1], hi)
        edges.append(h / 2 + 0.1)
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a > 0.05:
                world.wall((round(x, 4), round(a, 4)), (round(x, 4), round(b, 4)), round(t, 4))
        if len(world.walkers) < v["walkers"]:  # one through the first door, against the robot
            c = float(centres[0])
            world.walker([(x + 2.0, c), (x - 2.0, c)], v["speed"])
    _crossers(
        world, v["walkers"] - len(world.walkers), v["speed"], (-w / 2 + 2, w / 2 - 2), h,
        start=start, goal=goal,
    )  # fmt: skip
    return world.data(w, h, start, goal)


def _deadend(world: _World, v: dict) -> dict:
    rng, w, h = world.rng, v["width"], v["height"]
    depth, mouth = min(v["depth"], w - 4.0), min(v["mouth"], h - 1.5)
    x_mouth = -depth / 2 + float(rng.uniform(-0.5, 0.5))
    x_back = x_mouth + depth
    yc = float(rng.uniform(-1, 1) * max(0.0, h / 2 - mouth / 2 - 1.0))
    top, bottom = yc + mouth / 2, yc - mouth / 2
    t = 0.15
    if v["variant"] == 0:  # U-trap open to the west
        world.wall((x_mouth, top), (x_back, top), t)
        world.wall((x_mouth, bottom), (x_back, bottom), t)
        world.wall((x_back, bottom), (x_back, top), t)
    elif v["variant"] == 1:  # V funnel converging eastwards to a neck
        neck = min(v["neck"], mouth - 0.2) / 2
        world.wall((x_mouth, top), (x_back, yc + neck), t)
        world.wall((x_mouth, bottom), (x_back, yc - neck), t)
    else:  # a pocket: a wall across and a wall along one side
        world.wall((x_back, bottom), (x_back, top), t)
        side = top if rng.random() < 0.5 else bottom
        world.wall((x_mouth, side), (x_back, side), t)
    # The start on the trap's axis, from 2.5 m before the mouth (1) to deep inside (-1).
    s = v["inside"]
    sx = x_mouth - 2.5 * s if s >= 0 else x_mouth - s * (depth - 0.6)
    sx = max(sx, -w / 2 + 0.8)
    start = (round(sx, 4), round(yc + float(rng.uniform(-0.25, 0.25)) * mouth * 0.5, 4))
    goal = (round(min(x_back + float(rng.uniform(1.0, 2.5)), w / 2 - 0.6), 4), round(yc, 4))
    _crossers(
        world, v["walkers"], v["speed"], (x_back + 0.5, w / 2 - 0.5), h, start=start, goal=goal
    )
    return world.data(w, h, start, goal, spread=45.0)


def _crowd(world: _World, v: dict) -> dict:
    rng, w, h = world.rng, v["width"], v["height"]
    if v["variant"] == 1:
        cw = min(v["corridor"], h - 1.0)
        world.wall((-w / 2, cw / 2), (w / 2, cw / 2), 0.15)
        world.wall((-w / 2, -cw / 2), (w / 2, -cw / 2), 0.15)
        start = (-w / 2 + 1.0, float(rng.uniform(-cw / 2 + 0.6, cw / 2 - 0.6)))
        goal = (w / 2 - 1.0, float(rng.uniform(-cw / 2 + 0.6, cw / 2 - 0.6)))
        span = (-cw / 2 + 0.5, cw / 2 - 0.5)
        _oncoming(world, v["oncoming"] + v["crossing"], v["speed"], w, h, start=start, goal=goal,
                  y_span=span)  # fmt: skip
    else:
        start, goal = _bays(rng, w, h)
        _crossers(
            world, v["crossing"], v["speed"], (-w / 2 + 2, w / 2 - 2), h, start=start, goal=goal
        )
        _oncoming(world, v["oncoming"], v["speed"], w, h, start=start, goal=goal)
        for _ in range(v["clutter"]):
            x, y = rng.uniform(-w / 2 + 2, w / 2 - 2), rng.uniform(-h / 2 + 1, h / 2 - 1)
            if rng.random() < 0.5:
                world.cylinder(
                    round(float(x), 4), round(float(y), 4), round(float(rng.uniform(0.1, 0.4)), 4)
                )
            else:
                world.box(round(float(x), 4), round(float(y), 4), *np.round(rng.uniform(0.3, 1.0, 2), 4).tolist(),
                          round(float(rng.uniform(-90, 90)), 2))  # fmt: skip
    return world.data(w, h, start, goal)


def _mix(world: _World, v: dict) -> dict:
    from ._scene import point_clearance

    base = _MIX_BASES[v["base"]]
    inner = _draw_params(base, {"walkers": 0} if "walkers" in FAMILIES[base] else {}, world.rng)
    data = _BUILDERS[base](world, inner)  # in the base's (already mapped) frame
    w, h = data["arena"]["size"]
    start = (data["start"]["x"], data["start"]["y"])
    goal = (data["goal"]["x"], data["goal"]["y"])
    rng = world.rng
    # Extra posts and walkers go where the base left free space (a cheap test on
    # the fixed circles' and walls' centres; the parser and the free-path check decide).
    cyl = [o for o in data["obstacles"] if o["kind"] == "cylinder"]
    circles = np.array([[*o["center"], o["radius"]] for o in cyl], float).reshape(-1, 3)
    boxes = _boxes_of(data["obstacles"])
    lo, hi = np.array([-w / 2 + 0.5, -h / 2 + 0.5]), np.array([w / 2 - 0.5, h / 2 - 0.5])
    ends = np.array([start, goal], float)
    if v["posts"]:
        cand = rng.uniform(lo, hi, size=(v["posts"], 2))
        radii = np.round(rng.uniform(0.05, 0.15, v["posts"]), 4)
        ok = point_clearance(cand, boxes, circles) > 0.7
        ok &= np.hypot(*(cand[:, None] - ends[None]).transpose(2, 0, 1)).min(axis=1) > 1.0
        placed: list = []
        for p, r in zip(np.round(cand[ok], 4).tolist(), radii[ok].tolist(), strict=True):
            if all(math.dist(p, q) > 0.7 for q in placed):  # posts keep apart too
                placed.append(p)
                data["obstacles"].append({"kind": "cylinder", "center": p, "radius": r})
        if placed:
            circles = np.vstack([circles, [[*p, 0.15] for p in placed]])
    if v["walkers"]:
        a = rng.uniform(lo + 0.1, hi - 0.1, size=(v["walkers"], 2))
        b = rng.uniform(lo + 0.1, hi - 0.1, size=(v["walkers"], 2))
        t = np.linspace(0.0, 1.0, 20)[None, :, None]
        lines = a[:, None] + t * (b - a)[:, None]
        clear = point_clearance(lines.reshape(-1, 2), boxes, circles).reshape(len(a), -1)
        ok = (clear > 0.4).all(axis=1)
        ok &= np.hypot(*(a[:, None] - ends[None]).transpose(2, 0, 1)).min(axis=1) > 1.5
        for p, q in zip(np.round(a[ok], 4).tolist(), np.round(b[ok], 4).tolist(), strict=True):
            r = float(rng.uniform(*_WALKER_RADIUS))
            data["pedestrians"].append({"route": [p, q], "speed": v["speed"], "radius": r})
    return data


def _boxes_of(obstacles) -> np.ndarray:
    from ._scene import Box, box_array, wall_box

    out = []
    for o in obstacles:
        if o["kind"] == "wall":
            out.append(wall_box(o["from"], o["to"], o.get("thickness", 0.1)))
        elif o["kind"] == "box":
            (x, y), (sx, sy) = o["center"], o["size"]
            out.append(Box(x, y, sx / 2, sy / 2, math.radians(o["yaw"])))
    return box_array(out)


_BUILDERS = {
    "pillars": _pillars,
    "corridor": _corridor,
    "doorway": _doorway,
    "deadend": _deadend,
    "crowd": _crowd,
    "mix": _mix,
}

SCENARIO_SOURCES[GEN_PREFIX] = load_generated
