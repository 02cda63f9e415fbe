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

import numpy as np

from ._scene import point_clearance

__all__ = ["Crowd"]

TAU = 0.5  # s, relaxation time towards the preferred velocity
A_PED, B_PED = 2.0, 0.3  # m/s^2, m: repulsion between pedestrians and from the robot
A_OBS, B_OBS = 3.0, 0.15  # m/s^2, m: repulsion from static obstacles
ROBOT_RADIUS = 0.33  # m, the footprint's half-diagonal
WAYPOINT_REACHED = 0.3  # m
_DX, _DY = np.array([1.0, 0.0]), np.array([0.0, 1.0])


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
        self.routes = [np.asarray(r, float) for r in routes]
        self.speeds = np.asarray(speeds, float)
        self.radii = np.asarray(radii, float)
        self.boxes, self.circles = boxes, circles
        n = len(self.routes)
        self.pos = np.array([r[0] for r in self.routes], float).reshape(n, 2)
        self.vel = np.zeros((n, 2))
        self.target = np.array([1 % len(r) for r in self.routes], int)

    def __len__(self) -> int:
        return len(self.routes)

    @property
    def poses(self) -> np.ndarray:
        """``(n, 3)``: x, y and walking direction (rad; 0 when standing)."""
        heading = np.arctan2(self.vel[:, 1], self.vel[:, 0])
        return np.column_stack([self.pos, heading])

    def step(self, robot_xy, dt: float) -> None:
        """Advance every pedestrian by ``dt`` seconds, reacting to the robot at ``robot_xy``."""
        n = len(self)
        if n == 0:
            return
        goals = np.array([r[t] for r, t in zip(self.routes, self.target, strict=True)])
        to_goal = goals - self.pos
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        reached = dist < WAYPOINT_REACHED
        if reached.any():
            for i in np.flatnonzero(reached):
                self.target[i] = (self.target[i] + 1) % len(self.routes[i])
            goals = np.array([r[t] for r, t in zip(self.routes, self.target, strict=True)])
            to_goal = goals - self.pos
            dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        desired = to_goal / np.maximum(dist, 1e-9)[:, None] * self.speeds[:, None]
        force = (desired - self.vel) / TAU

        # Other pedestrians and the robot, as circles.
        others = np.vstack([self.pos, np.asarray(robot_xy, float)[None, :2]])
        other_r = np.append(self.radii, ROBOT_RADIUS)
        diff = self.pos[:, None, :] - others[None, :, :]
        d = np.hypot(diff[..., 0], diff[..., 1])
        np.fill_diagonal(d[:, :n], np.inf)
        gap = d - self.radii[:, None] - other_r[None, :]
        mag = A_PED * np.exp(-np.maximum(gap, 0.0) / B_PED)
        force += (mag[..., None] * diff / np.maximum(d, 1e-9)[..., None]).sum(axis=1)

        # Static obstacles: push along the clearance gradient (finite differences).
        if len(self.boxes) or len(self.circles):
            h = 1e-3
            probe = np.concatenate([self.pos, self.pos + _DX * h, self.pos + _DY * h])
            c = point_clearance(probe, self.boxes, self.circles).reshape(3, n)
            grad = np.column_stack([(c[1] - c[0]) / h, (c[2] - c[0]) / h])
            grad /= np.maximum(np.hypot(grad[:, 0], grad[:, 1]), 1e-9)[:, None]
            gap = c[0] - self.radii
            force += (A_OBS * np.exp(-np.maximum(gap, 0.0) / B_OBS))[:, None] * grad

        self.vel += force * dt
        speed = np.hypot(self.vel[:, 0], self.vel[:, 1])
        self.vel *= np.minimum(1.0, self.speeds / np.maximum(speed, 1e-9))[:, None]
        self.pos = self.pos + self.vel * dt
