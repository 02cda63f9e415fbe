"""Pedestrians: circles that walk waypoint routes with social-force avoidance.

Motion model (a reduced social-force model after Helbing and Molnar, 1995),
integrated with the control step ``dt``:

- Each pedestrian walks its route (a closed loop of waypoints) at its
  preferred speed ``v0``; it switches to the next waypoint within
  ``WAYPOINT_REACHED`` m of the current one.
- Acceleration ``a = (v0 * e - v) / TAU + sum of repulsions``, where ``e``
  points at the waypoint and each repulsion is
  ``A * exp(-gap / B) * n`` away from another pedestrian, the robot (a
  circle of ``ROBOT_RADIUS``) or the nearest point of a static obstacle,
  ``gap`` being the surface-to-surface distance.
- The speed is clipped to ``v0``, which the scenario loader guarantees is at
  most the robot's top speed (1 m/s), so a pedestrian is never faster than
  the robot.

The model is deterministic: it draws no random numbers.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["Crowd", "CrowdBatch"]

TAU = 0.5  # s, relaxation time towards the preferred velocity
A_PED, B_PED = 2.0, 0.3  # m/s^2, m: repulsion between pedestrians and from the robot
A_OBS, B_OBS = 3.0, 0.15  # m/s^2, m: repulsion from static obstacles
ROBOT_RADIUS = 0.33  # m, the footprint's half-diagonal
WAYPOINT_REACHED = 0.3  # m
_SERIAL = itertools.count()


class _Pairs:
    """One crowd's interaction pairs, in its own numbering; built once per episode.

    ``me``/``other`` list (pedestrian, other pedestrian or ``n`` = the robot);
    ``obstacle_me``/``obstacle`` list (pedestrian, obstacle) with the
    obstacle's parameters gathered per pair. A circle is a box of zero extent
    whose surface lies ``radius`` further out, so one formula serves both.
    """

    def __init__(self, crowd) -> None:
        n, radii = len(crowd.speeds), crowd.radii
        i, j = np.divmod(np.arange(n * (n + 1)), n + 1)
        keep = i != j  # nobody pushes themselves
        self.me, self.other = i[keep], j[keep]
        self.contact = radii[self.me] + np.append(radii, ROBOT_RADIUS)[self.other]
        boxes, circles = crowd.obstacles
        # Columns x, y, half_x, half_y, cos(yaw), sin(yaw), rounding.
        o = np.concatenate(
            [
                np.column_stack(
                    [boxes[:, :4], np.cos(boxes[:, 4]), np.sin(boxes[:, 4]), np.zeros(len(boxes))]
                ),
                np.column_stack(
                    [
                        circles[:, :2],
                        np.zeros((len(circles), 2)),
                        np.ones(len(circles)),
                        np.zeros(len(circles)),
                        circles[:, 2],
                    ]
                ),
            ]
        )
        self.obstacle_me = np.repeat(np.arange(n), len(o))
        o = np.tile(o, (n, 1))
        self.obstacle = tuple(o[:, :6].T)
        self.obstacle_reach = radii[self.obstacle_me] + o[:, 6]


class _Constants:
    """What a step needs that stays fixed for an episode, for one or several crowds.

    Interactions are pairs within each crowd (env): a pedestrian never sees
    another env's pedestrians, robot or obstacles, and the cost grows with
    the pairs of each env, not with the square of all of them. Centres are
    numbered ``[all pedestrians..., robot of env 0, robot of env 1, ...]``.
    """

    def __init__(self, crowds) -> None:
        sizes = [len(c.speeds) for c in crowds]
        first = np.cumsum([0, *sizes])
        self.n = int(first[-1])
        self.rows = np.arange(self.n)
        self.speeds = np.concatenate([c.speeds for c in crowds])
        self.radii = np.concatenate([c.radii for c in crowds])
        self.route_len = np.concatenate([c.route_len for c in crowds])
        k = max((c.routes.shape[1] for c in crowds), default=1)
        self.routes = np.concatenate(
            [np.pad(c.routes, ((0, 0), (0, k - c.routes.shape[1]), (0, 0))) for c in crowds]
        )
        pairs = [c.pairs for c in crowds]
        off = list(zip(pairs, first[:-1], sizes, strict=True))
        self.me = np.concatenate([p.me + o for p, o, _ in off])
        self.other = np.concatenate(
            [np.where(p.other < n, p.other + o, self.n + g) for g, (p, o, n) in enumerate(off)]
        )
        self.contact = np.concatenate([p.contact for p in pairs])
        self.obstacle_me = np.concatenate([p.obstacle_me + o for p, o, _ in off])
        bx, by, hx, hy, c, s = (
            np.concatenate(a) for a in zip(*(p.obstacle for p in pairs), strict=True)
        )
        # Rows x and y stacked, so that _obstacle_push does both axes in one call each.
        self.obstacle_centre = np.stack([bx, by])
        self.obstacle_half = np.stack([hx, hy])
        self.obstacle_cos, self.obstacle_sin = np.stack([c, c]), np.stack([s, -s])
        self.obstacle_reach = np.concatenate([p.obstacle_reach for p in pairs])


def _obstacle_push(k: _Constants, pos):
    """Gap and outward unit normal (2, pairs) from each (pedestrian, obstacle) pair's surface.

    :func:`~._scene.box_surface` with the x and y rows stacked, which halves the numpy calls;
    each number comes out of the same operations. With ``sin`` the rows ``(s, -s)``,
    ``r * cos + r[::-1] * sin`` is ``(rx c + ry s, ry c - rx s)``, the box-frame coordinates,
    and ``v * cos - v[::-1] * sin`` is ``(vx c - vy s, vy c + vx s)``, back in the world frame.
    """
    r = pos.T[:, k.obstacle_me] - k.obstacle_centre
    q = r * k.obstacle_cos + r[::-1] * k.obstacle_sin
    lxy = np.abs(q) - k.obstacle_half
    v = np.sign(q) * np.maximum(lxy, 0.0)
    out = np.hypot(v[0], v[1])
    gap = out + np.minimum(np.maximum(lxy[0], lxy[1]), 0.0)
    v = np.where(out == 0.0, q, v)  # inside: from the centre
    n = np.maximum(np.hypot(v[0], v[1]), 1e-12)
    return gap, (v * k.obstacle_cos - v[::-1] * k.obstacle_sin) / n


def _social_force(k: _Constants, pos, vel, target, robots, dt):
    """One step of the model for every pedestrian in ``k``; returns the new state."""
    to_goal = k.routes[k.rows, target] - pos
    dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
    reached = dist < WAYPOINT_REACHED
    if np.count_nonzero(reached):
        target = np.where(reached, (target + 1) % k.route_len, target)
        to_goal = k.routes[k.rows, target] - pos
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
    # A pedestrian standing on its only waypoint wants to stay there.
    desired = to_goal * (k.speeds / np.maximum(dist, WAYPOINT_REACHED))[:, None]
    force = (desired - vel) / TAU

    # Other pedestrians and the robot, as circles.
    diff = pos[k.me] - np.concatenate([pos, robots])[k.other]
    d = np.hypot(diff[:, 0], diff[:, 1])
    # x / -B rather than -x / B: the same number, one numpy call fewer.
    mag = A_PED * np.exp(np.maximum(d - k.contact, 0.0) / -B_PED) / np.maximum(d, 1e-9)
    fx = np.bincount(k.me, mag * diff[:, 0], k.n)
    fy = np.bincount(k.me, mag * diff[:, 1], k.n)

    # Static obstacles: push away from each one's nearest surface point.
    gap, normal = _obstacle_push(k, pos)
    push = A_OBS * np.exp(np.maximum(gap - k.obstacle_reach, 0.0) / -B_OBS) * normal
    fx += np.bincount(k.obstacle_me, push[0], k.n)
    fy += np.bincount(k.obstacle_me, push[1], k.n)

    force[:, 0] += fx
    force[:, 1] += fy
    vel = vel + force * dt
    speed = np.hypot(vel[:, 0], vel[:, 1])
    vel *= np.minimum(1.0, k.speeds / np.maximum(speed, 1e-9))[:, None]
    return pos + vel * dt, vel, target


class Crowd:
    """The pedestrians of one episode.

    Parameters
    ----------
    routes : list of ndarray of shape (k, 2)
        Each pedestrian's waypoints; it starts at the first and loops.
    speeds, radii : ndarray of shape (n,)
        Preferred (and maximum) speeds in m/s, radii in m.
    boxes, circles : ndarray
        The static scene (see :mod:`._scene`), for obstacle repulsion.
    """

    def __init__(self, *, routes, speeds, radii, boxes, circles) -> None:
        n = len(routes)
        self.speeds = np.asarray(speeds, float)
        self.radii = np.asarray(radii, float)
        self.obstacles = (boxes, circles)
        # Routes padded to one array so that a step indexes them without a Python loop.
        self.route_len = np.array([len(r) for r in routes], int)
        self.routes = np.zeros((n, max(self.route_len, default=1), 2))
        for i, r in enumerate(routes):
            self.routes[i, : len(r)] = r
        self.pos = self.routes[:, 0].copy()
        self.vel = np.zeros((n, 2))
        self.target = np.minimum(1, self.route_len - 1) if n else np.zeros(0, int)
        self.serial = next(_SERIAL)  # identifies the crowd to a CrowdBatch (ids get reused)
        self._pairs = self._constants = None

    @property
    def pairs(self) -> _Pairs:
        if self._pairs is None:
            self._pairs = _Pairs(self)
        return self._pairs

    def __len__(self) -> int:
        return len(self.pos)

    @property
    def poses(self) -> np.ndarray:
        """``(n, 3)``: x, y and walking direction (rad; 0 when standing)."""
        poses = np.empty((len(self.pos), 3))
        poses[:, :2] = self.pos
        poses[:, 2] = np.arctan2(self.vel[:, 1], self.vel[:, 0])
        return poses

    def step(self, robot_xy, dt: float) -> None:
        """Advance every pedestrian by ``dt`` seconds, reacting to the robot at ``robot_xy``."""
        if len(self):
            if self._constants is None:
                self._constants = _Constants([self])
            robot = np.asarray(robot_xy, float)[None, :2]
            self.pos, self.vel, self.target = _social_force(
                self._constants, self.pos, self.vel, self.target, robot, dt
            )


class CrowdBatch:
    """Steps the crowds of several envs in one set of numpy calls.

    Each :class:`Crowd` keeps its own state; a step gathers it, advances
    everyone with the same model as :meth:`Crowd.step`, and hands it back.
    """

    def __init__(self) -> None:
        self._key = None

    def step(self, crowds, robots: np.ndarray, dt: float) -> None:
        """Advance every crowd by ``dt``; ``robots[i]`` is env ``i``'s robot position."""
        key = tuple(c.serial for c in crowds)
        if key != self._key:
            self._constants, self._key = _Constants(crowds), key
            self._bounds = np.cumsum([len(c) for c in crowds])[:-1]
        if not self._constants.n:
            return
        pos, vel, target = _social_force(
            self._constants,
            np.concatenate([c.pos for c in crowds]),
            np.concatenate([c.vel for c in crowds]),
            np.concatenate([c.target for c in crowds]),
            np.asarray(robots, float)[:, :2],
            dt,
        )
        for c, p, v, t in zip(
            crowds,
            np.split(pos, self._bounds),
            np.split(vel, self._bounds),
            np.split(target, self._bounds),
            strict=True,
        ):
            c.pos, c.vel, c.target = p, v, t
