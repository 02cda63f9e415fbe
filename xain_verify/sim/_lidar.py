"""The 512-beam lidar, its occupancy grid, and the two world backends.

Beam ``i`` points at ``-120 + i * 240 / 511`` degrees from the heading
(+ is to the left) and reads the distance to the first shape it meets, or
``MAX_RANGE`` when it meets none within range. Two backends answer the same
questions (scan and collision) about the same primitives:

``PybulletWorld``
    The reference: the scene as pybullet bodies in a DIRECT client,
    ``rayTestBatch`` for the scan, ``getClosestPoints`` for collisions.
``FastWorld``
    Exact 2-D ray casting in numpy (slab test for boxes, quadratic for
    circles) and the separating-axis rule of :mod:`._scene`; about twenty
    times cheaper, and what training uses. ``tests/test_sim_lidar.py``
    checks that the two agree.
"""

from __future__ import annotations

import numpy as np

from ._scene import ROBOT_LENGTH, ROBOT_WIDTH, footprint_clearance

__all__ = ["BEAM_ANGLES", "MAX_RANGE", "N_BEAMS", "FastWorld", "GridFolder", "PybulletWorld"]

N_BEAMS = 512
MAX_RANGE = 4.0
#: Beam angles relative to the heading (rad), in beam order.
BEAM_ANGLES = np.deg2rad(-120.0 + np.arange(N_BEAMS) * 240.0 / (N_BEAMS - 1))
_COS, _SIN = np.cos(BEAM_ANGLES), np.sin(BEAM_ANGLES)
#: Heights (m) of the lidar plane and the robot's collision box in pybullet.
LIDAR_HEIGHT = 0.4
ROBOT_HEIGHT = 0.25
PEDESTRIAN_HEIGHT = 1.7


def cast_rays(pose, boxes: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Ranges of the 512 beams from ``pose`` against boxes and circles.

    Shapes farther than ``MAX_RANGE`` are culled first; the rest are tested
    against all beams at once, so the cost is ``O(beams x nearby shapes)``
    in a few numpy calls. A beam that starts inside a shape reads 0.
    """
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    ranges = np.full(N_BEAMS, MAX_RANGE)
    if len(circles):
        mx, my = x - circles[:, 0], y - circles[:, 1]
        near = np.hypot(mx, my) - circles[:, 2] < MAX_RANGE
        if near.any():
            mx, my, r = mx[near], my[near], circles[near, 2]
            c, s = np.cos(th), np.sin(th)
            dx, dy = c * _COS - s * _SIN, s * _COS + c * _SIN
            b = mx[:, None] * dx + my[:, None] * dy
            cc = (mx * mx + my * my - r * r)[:, None]
            disc = b * b - cc
            with np.errstate(invalid="ignore"):
                t = -b - np.sqrt(disc)
            t = np.where(cc < 0, 0.0, t)
            t[(disc < 0) | (t < 0)] = np.inf
            np.minimum(ranges, t.min(axis=0), out=ranges)
    if len(boxes):
        rx, ry = x - boxes[:, 0], y - boxes[:, 1]
        near = np.hypot(rx, ry) - np.hypot(boxes[:, 2], boxes[:, 3]) < MAX_RANGE
        if near.any():
            b = boxes[near]
            bc, bs = np.cos(b[:, 4]), np.sin(b[:, 4])
            rx, ry = rx[near], ry[near]
            ox = (rx * bc + ry * bs)[:, None]
            oy = (-rx * bs + ry * bc)[:, None]
            rc, rs = np.cos(th - b[:, 4])[:, None], np.sin(th - b[:, 4])[:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                ix = 1.0 / (rc * _COS - rs * _SIN)
                iy = 1.0 / (rs * _COS + rc * _SIN)
                hx, hy = b[:, 2:3], b[:, 3:4]
                t1, t2 = (-hx - ox) * ix, (hx - ox) * ix
                t3, t4 = (-hy - oy) * iy, (hy - oy) * iy
                tmin = np.fmax(np.fmin(t1, t2), np.fmin(t3, t4))
                tmax = np.fmin(np.fmax(t1, t2), np.fmax(t3, t4))
            t = np.where((tmax >= tmin) & (tmax >= 0), np.maximum(tmin, 0.0), np.inf)
            np.minimum(ranges, t.min(axis=0), out=ranges)
    return ranges


class GridFolder:
    """Folds a scan into the schema's radial occupancy grid.

    A cell ``(row, col)`` is 1 when some beam of sector ``col`` ends (reads
    less than ``MAX_RANGE``) at a range in ``[row_edges[row], row_edges[row + 1])``.
    Returns one frame, flat in the schema's ``row * cols + col`` order.
    """

    def __init__(self, grid) -> None:
        self.rows, self.cols = grid.rows, grid.cols
        self.row_edges = np.asarray(grid.row_edges_m, float)
        col_edges = np.asarray(grid.col_edges_deg, float)
        col = np.searchsorted(col_edges, np.rad2deg(BEAM_ANGLES), side="right") - 1
        self.beam_col = np.clip(col, 0, self.cols - 1)

    def __call__(self, ranges: np.ndarray) -> np.ndarray:
        row = np.searchsorted(self.row_edges, ranges, side="right") - 1
        ok = (row >= 0) & (row < self.rows) & (ranges < MAX_RANGE)
        cells = np.zeros(self.rows * self.cols, np.float32)
        cells[row[ok] * self.cols + self.beam_col[ok]] = 1.0
        return cells


class FastWorld:
    """The numpy backend: the scene as arrays, exact 2-D geometry."""

    name = "fast"

    def build(self, boxes: np.ndarray, circles: np.ndarray, ped_radii: np.ndarray) -> None:
        """Take the static scene and the pedestrians' radii for an episode."""
        self.boxes = boxes
        self.static_circles = circles
        self.ped_radii = np.asarray(ped_radii, float)

    def _circles(self, peds: np.ndarray) -> np.ndarray:
        if not len(peds):
            return self.static_circles
        return np.concatenate([self.static_circles, np.column_stack([peds, self.ped_radii])])

    def scan(self, pose, peds: np.ndarray) -> np.ndarray:
        """Ranges of the 512 beams at ``pose`` with the pedestrians at ``peds`` (n, 2)."""
        return cast_rays(pose, self.boxes, self._circles(peds))

    def collides(self, pose, peds: np.ndarray) -> bool:
        """Whether the footprint at ``pose`` overlaps a shape or a pedestrian."""
        gaps = footprint_clearance(pose, self.boxes, self._circles(peds))
        return bool(gaps.size) and bool(gaps.min() < 0)

    def close(self) -> None:
        """Nothing to release."""


class PybulletWorld:
    """The pybullet backend: one DIRECT client, connected on first build.

    Every call passes ``physicsClientId``; the client lives until
    :meth:`close`. The robot is a box of the footprint's size below the
    lidar plane, so beams never hit it; pedestrians are cylinders moved with
    ``resetBasePositionAndOrientation``.
    """

    name = "pybullet"

    def __init__(self) -> None:
        self.client = None

    def build(self, boxes: np.ndarray, circles: np.ndarray, ped_radii: np.ndarray) -> None:
        """Rebuild the scene for an episode (connecting the client the first time)."""
        import pybullet as p

        self._p = p
        if self.client is None:
            self.client = p.connect(p.DIRECT)
        cid = self.client
        p.resetSimulation(physicsClientId=cid)
        self.obstacles = []
        for x, y, hx, hy, yaw in boxes:
            shape = p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[hx, hy, 0.5], physicsClientId=cid
            )
            orn = p.getQuaternionFromEuler([0, 0, yaw])
            body = p.createMultiBody(0, shape, -1, [x, y, 0.5], orn, physicsClientId=cid)
            self.obstacles.append(body)
        for x, y, r in circles:
            shape = p.createCollisionShape(
                p.GEOM_CYLINDER, radius=r, height=1.0, physicsClientId=cid
            )
            self.obstacles.append(p.createMultiBody(0, shape, -1, [x, y, 0.5], physicsClientId=cid))
        self.peds = []
        for r in ped_radii:
            shape = p.createCollisionShape(
                p.GEOM_CYLINDER, radius=float(r), height=PEDESTRIAN_HEIGHT, physicsClientId=cid
            )
            pos = [0, 0, PEDESTRIAN_HEIGHT / 2]
            self.peds.append(p.createMultiBody(0, shape, -1, pos, physicsClientId=cid))
        shape = p.createCollisionShape(
            p.GEOM_BOX,
            halfExtents=[ROBOT_LENGTH / 2, ROBOT_WIDTH / 2, ROBOT_HEIGHT / 2],
            physicsClientId=cid,
        )
        self.robot = p.createMultiBody(0, shape, -1, [0, 0, ROBOT_HEIGHT / 2], physicsClientId=cid)
        self._from = np.zeros((N_BEAMS, 3))
        self._to = np.zeros((N_BEAMS, 3))
        self._from[:, 2] = self._to[:, 2] = LIDAR_HEIGHT
        self._placed = None

    def _place(self, pose, peds: np.ndarray) -> None:
        key = (tuple(pose), peds.tobytes())
        if key == self._placed:
            return
        p, cid = self._p, self.client
        for body, (px, py) in zip(self.peds, peds, strict=True):
            p.resetBasePositionAndOrientation(
                body, [px, py, PEDESTRIAN_HEIGHT / 2], [0, 0, 0, 1], physicsClientId=cid
            )
        orn = p.getQuaternionFromEuler([0, 0, pose[2]])
        p.resetBasePositionAndOrientation(
            self.robot, [pose[0], pose[1], ROBOT_HEIGHT / 2], orn, physicsClientId=cid
        )
        self._placed = key

    def scan(self, pose, peds: np.ndarray) -> np.ndarray:
        """Ranges of the 512 beams by ``rayTestBatch``."""
        self._place(pose, peds)
        x, y, th = pose
        self._from[:, 0], self._from[:, 1] = x, y
        self._to[:, 0] = x + MAX_RANGE * np.cos(th + BEAM_ANGLES)
        self._to[:, 1] = y + MAX_RANGE * np.sin(th + BEAM_ANGLES)
        hits = self._p.rayTestBatch(self._from, self._to, physicsClientId=self.client)
        ranges = np.array([h[2] if h[0] >= 0 else 1.0 for h in hits]) * MAX_RANGE
        return ranges

    def collides(self, pose, peds: np.ndarray) -> bool:
        """Whether the robot box touches another body with negative distance."""
        self._place(pose, peds)
        p, cid = self._p, self.client
        lo, hi = p.getAABB(self.robot, physicsClientId=cid)
        nearby = p.getOverlappingObjects(lo, hi, physicsClientId=cid) or ()
        for body, _link in nearby:
            if body == self.robot:
                continue
            points = p.getClosestPoints(self.robot, body, 0.0, physicsClientId=cid)
            if any(pt[8] < 0 for pt in points):
                return True
        return False

    def close(self) -> None:
        """Disconnect the client (safe to call twice)."""
        if self.client is not None:
            self._p.disconnect(physicsClientId=self.client)
            self.client = None


def make_world(backend: str):
    """A fresh world for ``backend`` (``"pybullet"`` or ``"fast"``)."""
    if backend == "fast":
        return FastWorld()
    if backend == "pybullet":
        return PybulletWorld()
    raise ValueError(f"unknown backend {backend!r}; use 'pybullet' or 'fast'")
