"""The warehouse world: rooms with doors, a hall with shelf blocks, and the person.

Geometry (m; the arena is 16 x 12, centred on the origin)::

    y = 6  +--------------------------------------------------+
           |                     top aisle                    |
           |   [shelf block A 4x2 pods]   [shelf block B]     |  y 1.0 .. 2.8
           |                    front aisle                   |
    y = -2 +----  ----+-----  ---+---  -----+----------  -----+  room wall, 4 doors
           |  room 0  |  room 1  |  room 2  |     room 3      |
    y = -6 +----------+----------+----------+-----------------+
          x=-8       -4          0          4                 8

- Four rooms 4 x 4 m along the bottom, each with one 1.2 m door in its top wall
  (door centres at -6.8, -1.4, 1.4 and 6.8); walls are 0.15 m thick boxes.
- Two shelf blocks of 4 x 2 pods, each pod a 0.9 x 0.9 m box (the footprint of
  pybullet_data's ``kiva_shelf``). Both backends see boxes, so they stay equal.
- The person walks a closed route of waypoints in the hall at a constant speed
  and waits while the robot stands in its path (:func:`.in_path`). Routes: a
  loop round block A, one round block B, and one round both that passes the
  doors, each in either direction.

Per episode (drawn with the env's ``np_random``): the robot's room, its pose
in the room (stages 1 and 2) or near the person (stage 3), the person's route,
its starting point on the route and its speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._scene import Box, box_array, footprint_clearance, wall_box
from ._warehouse_metrics import PERSON_RADIUS, in_path

__all__ = ["ARENA", "Person", "WarehouseMap", "warehouse_map"]

ARENA = (-8.0, -6.0, 8.0, 6.0)
_WALL = 0.15  # interior walls (m)
_BORDER = 0.2  # arena walls, just outside the arena as in the scenario files (m)
_ROOM_TOP = -2.0
_ROOMS = ((-8.0, -4.0), (-4.0, 0.0), (0.0, 4.0), (4.0, 8.0))
_DOORS = (-6.8, -1.4, 1.4, 6.8)
DOOR_WIDTH = 1.2
POD = 0.9  # shelf pod side (m)
_BLOCKS = ((-5.5, 1.0), (1.9, 1.0))  # lower-left corners of the two 4 x 2 shelf blocks
_ROUTES = (
    ((-6.5, 0.0), (-0.9, 0.0), (-0.9, 3.8), (-6.5, 3.8)),  # round block A
    ((0.9, 0.0), (6.5, 0.0), (6.5, 3.8), (0.9, 3.8)),  # round block B
    ((-6.8, -0.8), (6.8, -0.8), (6.8, 4.8), (-6.8, 4.8)),  # round both, past the doors
)
#: How far into the hall (m) the robot centre must be, beyond the room wall, to have left.
EXIT_MARGIN = 0.5


@dataclass(frozen=True)
class WarehouseMap:
    """The static warehouse.

    Attributes
    ----------
    arena : tuple
        ``(xmin, ymin, xmax, ymax)`` of the free interior.
    boxes : ndarray of shape (n, 5)
        Every static shape (walls and shelf pods), see :mod:`._scene`.
    shelves : ndarray of shape (k, 5)
        The shelf pods alone (a subset of ``boxes``).
    rooms : tuple of (xmin, ymin, xmax, ymax)
    doors : ndarray of shape (n_rooms, 2)
        Centre of each room's door.
    routes : tuple of ndarray of shape (k, 2)
        The person's routes (closed loops), each direction listed.
    room_top : float
        The y of the rooms' wall towards the hall.
    """

    arena: tuple
    boxes: np.ndarray
    shelves: np.ndarray
    rooms: tuple
    doors: np.ndarray
    routes: tuple
    room_top: float

    def exit_point(self, room: int) -> np.ndarray:
        """The point 2 m into the hall straight out of ``room``'s door: stage 1's target.

        Beyond the exit line (:meth:`left_room`), so that a controller that stops
        short of its target (a follower) still leaves the room.
        """
        return np.array([self.doors[room, 0], self.room_top + 2.0])

    def left_room(self, xy) -> bool:
        """Whether a robot centre at ``xy`` is in the hall, past the rooms' wall."""
        return bool(xy[1] >= self.room_top + _WALL / 2 + EXIT_MARGIN)


def warehouse_map() -> WarehouseMap:
    """Build the warehouse of the module docstring."""
    x0, y0, x1, y1 = ARENA
    w, h = x1 - x0, y1 - y0
    t = _BORDER
    boxes = [
        Box(0.0, y0 - t / 2, w / 2 + t, t / 2),
        Box(0.0, y1 + t / 2, w / 2 + t, t / 2),
        Box(x0 - t / 2, 0.0, t / 2, h / 2 + t),
        Box(x1 + t / 2, 0.0, t / 2, h / 2 + t),
    ]
    # The rooms' wall towards the hall, with a gap per door.
    edges = [x0]
    for d in _DOORS:
        edges += [d - DOOR_WIDTH / 2, d + DOOR_WIDTH / 2]
    edges.append(x1)
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        boxes.append(wall_box((a, _ROOM_TOP), (b, _ROOM_TOP), _WALL))
    for _, right in _ROOMS[:-1]:
        boxes.append(wall_box((right, y0), (right, _ROOM_TOP + _WALL / 2), _WALL))
    shelves = [
        Box(bx + (i + 0.5) * POD, by + (j + 0.5) * POD, POD / 2, POD / 2)
        for bx, by in _BLOCKS
        for i in range(4)
        for j in range(2)
    ]
    routes = []
    for r in _ROUTES:
        routes.append(np.array(r, float))
        routes.append(np.array(r[::-1], float))
    return WarehouseMap(
        arena=ARENA,
        boxes=box_array(boxes + shelves),
        shelves=box_array(shelves),
        rooms=tuple((a, y0, b, _ROOM_TOP) for a, b in _ROOMS),
        doors=np.array([[d, _ROOM_TOP] for d in _DOORS]),
        routes=tuple(routes),
        room_top=_ROOM_TOP,
    )


class Person:
    """The person the robot finds and follows: a kinematic walker on a closed route.

    At each step, after the robot has moved, the person waits if the robot
    stands in its path (:func:`~._warehouse_metrics.in_path`); otherwise it
    walks ``speed * dt`` towards its current waypoint, stopping on the
    waypoint when it is nearer than that and then heading for the next one.
    It does not steer round the robot or anything else: the routes keep clear
    of walls and shelves. Deterministic.

    Parameters
    ----------
    route : ndarray of shape (k, 2)
        Waypoints of the closed loop.
    start : ndarray of shape (2,)
        Where the person starts (on the route).
    target : int
        Index of the waypoint it walks towards first.
    speed : float
        m/s.
    """

    radius = PERSON_RADIUS

    def __init__(self, *, route, start, target: int, speed: float) -> None:
        self.route = np.asarray(route, float)
        self.pos = np.asarray(start, float).copy()
        self.target = int(target)
        self.speed = float(speed)
        self.waiting = False

    @property
    def heading(self) -> float:
        """Direction (rad) towards the current waypoint: where the person wants to go."""
        d = self.route[self.target] - self.pos
        return float(np.arctan2(d[1], d[0]))

    @property
    def poses(self) -> np.ndarray:
        """``(1, 3)``: x, y and :attr:`heading`, like a crowd's poses."""
        return np.array([[self.pos[0], self.pos[1], self.heading]])

    def step(self, robot_xy, dt: float) -> None:
        """Wait (the robot is in the way) or walk one step."""
        self.waiting = bool(in_path(robot_xy, self.pos, self.heading))
        if self.waiting:
            return
        d = self.route[self.target] - self.pos
        dist = float(np.hypot(d[0], d[1]))
        step = self.speed * dt
        if dist <= step:
            self.pos = self.route[self.target].copy()
            self.target = (self.target + 1) % len(self.route)
        else:
            self.pos = self.pos + d * (step / dist)


def sample_person(rng: np.random.Generator, world: WarehouseMap, speed) -> Person:
    """A person on a random route, at a random point of it, with a speed drawn from ``speed``."""
    route = world.routes[int(rng.integers(len(world.routes)))]
    k = int(rng.integers(len(route)))
    a, b = route[k], route[(k + 1) % len(route)]
    start = a + float(rng.uniform(0.0, 1.0)) * (b - a)
    return Person(
        route=route,
        start=start,
        target=(k + 1) % len(route),
        speed=float(rng.uniform(*speed)),
    )


def sample_room_pose(rng: np.random.Generator, world: WarehouseMap, room: int) -> np.ndarray:
    """A robot pose in ``room``, clear of its walls, with a uniform heading."""
    xmin, ymin, xmax, ymax = world.rooms[room]
    m = 0.6
    return np.array(
        [
            rng.uniform(xmin + m, xmax - m),
            rng.uniform(ymin + m, ymax - m),
            rng.uniform(-np.pi, np.pi),
        ]
    )


def sample_near_person(
    rng: np.random.Generator, world: WarehouseMap, person: Person, distance
) -> np.ndarray | None:
    """A robot pose ``distance`` (a range, m) from the person, in the hall, facing the person
    within 45 degrees; ``None`` if 50 tries find no free one."""
    for _ in range(50):
        d = rng.uniform(*distance)
        a = rng.uniform(-np.pi, np.pi)
        xy = person.pos + d * np.array([np.cos(a), np.sin(a)])
        heading = a + np.pi + rng.uniform(-np.pi / 4, np.pi / 4)
        pose = np.array([xy[0], xy[1], (heading + np.pi) % (2 * np.pi) - np.pi])
        if not world.left_room(xy):
            continue
        x0, y0, x1, y1 = world.arena
        if not (x0 + 0.4 <= xy[0] <= x1 - 0.4 and y0 + 0.4 <= xy[1] <= y1 - 0.4):
            continue
        if footprint_clearance(pose, world.boxes, np.zeros((0, 3))).min() > 0.1:
            return pose
    return None
