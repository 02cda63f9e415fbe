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

from ._scene import surface_offsets

__all__ = ["Crowd"]

TAU = 0.5  # s, relaxation time towards the preferred velocity
A_PED, B_PED = 2.0, 0.3  # m/s^2, m: repulsion between pedestrians and from the robot
A_OBS, B_OBS = 3.0, 0.15  # m/s^2, m: repulsion from static obstacles
ROBOT_RADIUS = 0.33  # m, the footprint's half-diagonal
WAYPOINT_REACHED = 0.3  # m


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
        self._rows = np.arange(n)
        # Contact distances to the other pedestrians and the robot; -inf on the
        # diagonal so that a pedestrian does not push itself.
        self._contact = self.radii[:, None] + np.append(self.radii, ROBOT_RADIUS)[None, :]
        self._contact[self._rows, self._rows] = -np.inf
        self._centres = np.zeros((n + 1, 2))

    def __len__(self) -> int:
        return len(self.pos)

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
        to_goal = self.routes[self._rows, self.target] - self.pos
        reached = np.hypot(to_goal[:, 0], to_goal[:, 1]) < WAYPOINT_REACHED
        if reached.any():
            self.target = np.where(reached, (self.target + 1) % self.route_len, self.target)
            to_goal = self.routes[self._rows, self.target] - self.pos
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        # A pedestrian standing on its only waypoint wants to stay there.
        desired = to_goal * (self.speeds / np.maximum(dist, WAYPOINT_REACHED))[:, None]
        force = (desired - self.vel) / TAU

        # Other pedestrians and the robot, as circles.
        self._centres[:n], self._centres[n] = self.pos, robot_xy[:2]
        diff = self.pos[:, None, :] - self._centres[None, :, :]
        d = np.hypot(diff[..., 0], diff[..., 1])
        gap = np.maximum(d - self._contact, 0.0)
        mag = A_PED * np.exp(-gap / B_PED) / np.maximum(d, 1e-9)
        force += (mag[..., None] * diff).sum(axis=1)

        # Static obstacles: push away from each one's nearest surface point.
        gap, normal = surface_offsets(self.pos, *self.obstacles)
        if gap.shape[1]:
            mag = A_OBS * np.exp(-np.maximum(gap - self.radii[:, None], 0.0) / B_OBS)
            force += (mag[..., None] * normal).sum(axis=1)

        self.vel += force * dt
        speed = np.hypot(self.vel[:, 0], self.vel[:, 1])
        self.vel *= np.minimum(1.0, self.speeds / np.maximum(speed, 1e-9))[:, None]
        self.pos = self.pos + self.vel * dt
