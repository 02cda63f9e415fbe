"""A drawn world: a scenario with every value fixed, and its free-path check.

A :class:`World` holds the tables of a scenario file (see
:mod:`xain_verify.sim._scenario`) in which every value is a number, never a
``[low, high]`` range and never a random group, so that every reset of the
env builds the same scene. Its TOML text is the one source of truth: the
harness runs the scenario parsed from :meth:`World.to_toml`, which is exactly
what ``xain-verify eval --scenario FILE`` runs from the written file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass

import numpy as np

from ..sim.scene import ROBOT_LENGTH, ROBOT_WIDTH, Scenario, parse_scenario, point_clearance

#: Free-path grid: cell size (m), and the clearance a cell centre needs (m):
#: the footprint's circumscribed radius (the robot may turn anywhere on the
#: path) plus a margin, so that a path exists with room to spare and a failure
#: is the policy's, not a squeeze the footprint barely fits through.
GRID_CELL = 0.1
PATH_CLEARANCE = math.hypot(ROBOT_LENGTH / 2, ROBOT_WIDTH / 2) + 0.15


@dataclass(frozen=True, eq=False)
class World:
    """One fixed world: the tables of a scenario file without random parts.

    Attributes
    ----------
    data : dict
        Scenario tables (``arena``, ``start``, ``goal``, ``obstacles``,
        ``pedestrians``, ``max_steps``, ...), every value a number.
    """

    data: dict

    def to_toml(self) -> str:
        """The scenario file's text."""
        return _dump_toml(self.data)

    def to_scenario(self) -> Scenario:
        """The :class:`~xain_verify.sim.Scenario` that the file's text parses to."""
        name = self.data.get("name", "world")
        return parse_scenario(tomllib.loads(self.to_toml()), path=f"{name}.toml")

    @property
    def n_obstacles(self) -> int:
        return len(self.data.get("obstacles", []))

    @property
    def n_pedestrians(self) -> int:
        return len(self.data.get("pedestrians", []))

    def __eq__(self, other) -> bool:
        return isinstance(other, World) and self.to_toml() == other.to_toml()

    def __hash__(self) -> int:
        return hash(self.to_toml())

    def __repr__(self) -> str:
        # What hypothesis prints for a falsifying example: short enough to read.
        s, g = self.data["start"], self.data["goal"]
        return (
            f"World({self.n_obstacles} obstacles, {self.n_pedestrians} pedestrians, "
            f"start ({s['x']:.2f}, {s['y']:.2f}, {s['heading']:.0f} deg), "
            f"goal ({g['x']:.2f}, {g['y']:.2f}))"
        )


def free_grid(arena, boxes, circles, *, clearance: float = PATH_CLEARANCE):
    """Occupancy grid of the arena for a disc of radius ``clearance``.

    Parameters
    ----------
    arena : tuple
        ``(xmin, ymin, xmax, ymax)`` of the free interior; its edge counts as a wall.
    boxes, circles : ndarray
        Static shapes (see :mod:`xain_verify.sim._scene`).

    Returns
    -------
    free : ndarray of bool, shape (ny, nx)
        True where a cell centre is at least ``clearance`` from every shape and the edge.
    centres : ndarray of shape (ny, nx, 2)
    """
    xmin, ymin, xmax, ymax = arena
    xs = np.arange(xmin + GRID_CELL / 2, xmax, GRID_CELL)
    ys = np.arange(ymin + GRID_CELL / 2, ymax, GRID_CELL)
    centres = np.stack(np.meshgrid(xs, ys), axis=-1)
    flat = centres.reshape(-1, 2)
    gap = point_clearance(flat, boxes, circles)
    edge = np.minimum.reduce(
        [flat[:, 0] - xmin, xmax - flat[:, 0], flat[:, 1] - ymin, ymax - flat[:, 1]]
    )
    return (np.minimum(gap, edge) >= clearance).reshape(centres.shape[:2]), centres


def components(free: np.ndarray) -> np.ndarray:
    """Label the 4-connected free regions (0 = occupied), with :func:`scipy.ndimage.label`."""
    from scipy import ndimage

    return ndimage.label(free)[0]


def cell_of(point, arena, shape) -> tuple[int, int]:
    """The (row, col) grid cell holding ``point``, clipped into the grid."""
    col = min(max(int((point[0] - arena[0]) / GRID_CELL), 0), shape[1] - 1)
    row = min(max(int((point[1] - arena[1]) / GRID_CELL), 0), shape[0] - 1)
    return row, col


def has_free_path(scenario: Scenario, start, goal, *, clearance: float = PATH_CLEARANCE) -> bool:
    """Whether a disc of radius ``clearance`` can move from ``start`` to ``goal`` (x, y)
    among the scenario's static shapes (pedestrians move, so they do not count)."""
    boxes, circles = scenario._arrays
    free, _ = free_grid(scenario.arena, boxes, circles, clearance=clearance)
    labels = components(free)
    a = labels[cell_of(start, scenario.arena, free.shape)]
    return bool(a) and a == labels[cell_of(goal, scenario.arena, free.shape)]


# A TOML writer for the few types scenario files use (the standard library only reads TOML).
def _dump_toml(data: dict) -> str:
    lines, tables = [], []
    for key, value in data.items():
        if isinstance(value, dict):
            tables.append((f"[{key}]", value))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tables.extend((f"[[{key}]]", v) for v in value)
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for header, table in tables:
        lines += ["", header]
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")
