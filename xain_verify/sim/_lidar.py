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
    circles) and the separating-axis rule of :mod:`._scene`: several times
    cheaper (``benchmarks/sim.py``), batched over envs by :class:`FastBatch`,
    and what training uses. ``tests/sim/test_sim_lidar.py`` checks that the two
    agree.
"""

from __future__ import annotations

import math

import numpy as np

from ._scene import ROBOT_LENGTH, ROBOT_WIDTH, footprint_clearance

__all__ = [
    "BEAM_ANGLES",
    "MAX_RANGE",
    "N_BEAMS",
    "FastBatch",
    "FastWorld",
    "GridFolder",
    "PybulletWorld",
]

N_BEAMS = 512
MAX_RANGE = 4.0
#: Beam angles relative to the heading (rad), in beam order.
BEAM_ANGLES = np.deg2rad(-120.0 + np.arange(N_BEAMS) * 240.0 / (N_BEAMS - 1))
_COS, _SIN = np.cos(BEAM_ANGLES), np.sin(BEAM_ANGLES)
#: Heights (m) of the lidar plane and the robot's collision box in pybullet.
LIDAR_HEIGHT = 0.4
ROBOT_HEIGHT = 0.25
PEDESTRIAN_HEIGHT = 1.7
#: Farthest a shape's surface can be from the robot centre and still touch the footprint.
_REACH = math.hypot(ROBOT_LENGTH / 2, ROBOT_WIDTH / 2)

_A0 = float(BEAM_ANGLES[0])
_STEP = float(BEAM_ANGLES[1] - BEAM_ANGLES[0])
#: A span reaching past this (either way) may wrap round behind the robot into the field of view.
_WRAP = 4 * np.pi / 3
_CORNERS = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], float)


def _beam_pairs(beta, lo, hi, inside, offset):
    """(shape, cell) pairs worth testing: the beams within each shape's angular span.

    ``beta`` is the bearing of each shape's centre from the heading and
    ``[beta + lo, beta + hi]`` its angular span; a shape around the robot, or
    whose span may wrap round into the field of view, gets every beam. Pairs
    come sorted by shape. Spans are widened by one beam each side so that
    rounding never drops a hit. A pair's cell is ``offset[shape] + beam``, its
    place in the flattened ``(n_poses, N_BEAMS)`` scans. Returns ``shape`` and
    ``cell`` per pair, and ``end``: the cumulative pair count per shape.
    """
    # These arrays are tiny, so call overhead is the cost: array methods rather than the np.*
    # wrappers, and float scalars with float arrays (a Python int needs a slower conversion).
    wide = inside | (beta + hi >= _WRAP) | (beta + lo <= -_WRAP)
    first = np.maximum(np.ceil((beta + lo - _A0) / _STEP) - 1.0, 0.0)
    last = np.minimum(np.floor((beta + hi - _A0) / _STEP) + 1.0, N_BEAMS - 1.0)
    first[wide], last[wide] = 0, N_BEAMS - 1
    first, last = first.astype(np.intp), last.astype(np.intp)
    count = np.maximum(last - first + 1, 0)
    end = count.cumsum()
    shape = np.arange(len(count)).repeat(count)
    cell = np.arange(end[-1]) + (first + offset - (end - count)).repeat(count)
    return shape, cell, end


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


class _Boxes:
    """Boxes with the per-box quantities a scan needs, computed once per episode."""

    def __init__(self, boxes: np.ndarray) -> None:
        self.array = boxes
        # Contiguous columns: gathers and arithmetic on them are cheaper than on strided views.
        self.x, self.y, self.hx, self.hy = (boxes[:, i].copy() for i in range(4))
        self.cos, self.sin = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
        ex, ey = boxes[:, 2:3] * _CORNERS[:, 0], boxes[:, 3:4] * _CORNERS[:, 1]
        self.corner_x = boxes[:, 0:1] + self.cos[:, None] * ex - self.sin[:, None] * ey
        self.corner_y = boxes[:, 1:2] + self.sin[:, None] * ex + self.cos[:, None] * ey


def _cast(poses, prepared: _Boxes, box_env, circles, circle_env):
    """Scans from several poses at once, each against the shapes of its own env.

    Parameters
    ----------
    poses : ndarray of shape (n, 3)
    prepared : _Boxes
        All envs' boxes; ``box_env[i]`` is the env (row of ``poses``) box ``i`` belongs to.
    circles : ndarray of shape (m, 3)
        All envs' circles, pedestrians included; ``circle_env`` likewise.

    Returns
    -------
    ranges : ndarray of shape (n, 512)
    box_gap, circle_gap : ndarray
        Each shape's distance from its env's robot centre (0 inside a box).
    """
    px, py, pth = poses[:, 0], poses[:, 1], poses[:, 2]
    bc, bs = prepared.cos, prepared.sin
    xb, yb = px[box_env], py[box_env]
    rx, ry = xb - prepared.x, yb - prepared.y
    ox, oy = rx * bc + ry * bs, ry * bc - rx * bs
    box_gap = np.hypot(
        np.maximum(np.abs(ox) - prepared.hx, 0.0), np.maximum(np.abs(oy) - prepared.hy, 0.0)
    )
    mx, my = px[circle_env] - circles[:, 0], py[circle_env] - circles[:, 1]
    circle_gap = np.hypot(mx, my) - circles[:, 2]
    ranges = np.empty((len(poses), N_BEAMS))
    ranges.fill(MAX_RANGE)
    nb_ = (box_gap < MAX_RANGE).nonzero()[0]
    nc_ = (circle_gap < MAX_RANGE).nonzero()[0]
    nb = len(nb_)
    if not (nb or len(nc_)):
        return ranges, box_gap, circle_gap
    # Angular spans: exact from the corners for boxes, from the tangents for circles.
    env_b, env_c = box_env[nb_], circle_env[nc_]
    rxb, ryb, bcb, bsb, thb = rx[nb_], ry[nb_], bc[nb_], bs[nb_], pth[env_b]
    cx = prepared.corner_x[nb_] - xb[nb_][:, None]
    cy = prepared.corner_y[nb_] - yb[nb_][:, None]
    beta_b = _wrap(np.arctan2(-ryb, -rxb) - thb)
    delta = _wrap(np.arctan2(cy, cx) - (thb + beta_b)[:, None])
    mxc, myc, rc = mx[nc_], my[nc_], circles[nc_, 2]
    dc = np.hypot(mxc, myc)
    alpha = np.arcsin(np.minimum(rc / dc, 1.0))
    k, cell, end = _beam_pairs(
        np.concatenate([beta_b, _wrap(np.arctan2(-myc, -mxc) - pth[env_c])]),
        np.concatenate([np.minimum.reduce(delta, axis=1), -alpha]),
        np.concatenate([np.maximum.reduce(delta, axis=1), alpha]),
        np.concatenate([box_gap[nb_] == 0.0, rc >= dc]),
        np.concatenate([env_b, env_c]) * N_BEAMS,
    )
    split = int(end[nb - 1]) if nb else 0  # the box pairs come first
    # Beam directions in the world frame, per (pose, beam) rather than per pair.
    c, s = np.cos(pth)[:, None], np.sin(pth)[:, None]
    dx = (c * _COS - s * _SIN).reshape(-1)[cell]
    dy = (s * _COS + c * _SIN).reshape(-1)[cell]
    t = np.empty(len(cell))
    # Boxes: slab test in each box's frame; the slab bounds are per box, gathered per pair.
    kb = k[:split]
    bck, bsk, dxb, dyb = bcb[kb], bsb[kb], dx[:split], dy[:split]
    ux = bck * dxb + bsk * dyb
    uy = bck * dyb - bsk * dxb
    oxb, oyb, hx, hy = ox[nb_], oy[nb_], prepared.hx[nb_], prepared.hy[nb_]
    ix, iy = 1.0 / ux, 1.0 / uy
    t1, t2 = (-hx - oxb)[kb] * ix, (hx - oxb)[kb] * ix
    t3, t4 = (-hy - oyb)[kb] * iy, (hy - oyb)[kb] * iy
    tmin = np.fmax(np.fmin(t1, t2), np.fmin(t3, t4))
    tmax = np.fmin(np.fmax(t1, t2), np.fmax(t3, t4))
    # A hit unless the exit is before the entry or behind the robot (tmax >= max(tmin, 0)).
    near = np.maximum(tmin, 0.0)
    t[:split] = np.where(tmax >= near, near, np.inf)
    # Circles: nearest root of |m + t u|^2 = r^2.
    kc = k[split:] - nb
    mxk, myk = mxc[kc], myc[kc]
    b = mxk * dx[split:] + myk * dy[split:]
    cc = (mxc * mxc + myc * myc - rc**2)[kc]
    disc = b * b - cc
    tc = np.where(cc < 0.0, 0.0, -b - np.sqrt(disc))
    tc[(disc < 0.0) | (tc < 0.0)] = np.inf
    t[split:] = tc
    np.minimum.at(ranges.reshape(-1), cell, t)
    return ranges, box_gap, circle_gap


def cast_rays(pose, boxes: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Ranges of the 512 beams from ``pose`` against boxes and circles.

    Shapes farther than ``MAX_RANGE`` are culled, and each remaining shape is
    tested only against the beams that can meet its bounding circle, so the
    cost grows with the number of (beam, nearby shape) pairs, all in a few
    numpy calls without a Python loop. A beam that starts inside a shape reads 0.
    """
    one = np.asarray(pose, float)[None, :3]
    with np.errstate(divide="ignore", invalid="ignore"):
        ranges = _cast(
            one,
            _Boxes(boxes),
            np.zeros(len(boxes), np.intp),
            circles,
            np.zeros(len(circles), np.intp),
        )[0]
    return ranges[0]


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
        # One lookup per call. The rows' edges and MAX_RANGE cut the ranges into intervals that
        # each lie in one row (or none) and wholly below MAX_RANGE (or not); _cell maps
        # (interval, beam) to its cell, or to a spare cell n for beams that light nothing.
        self._edges = np.union1d(self.row_edges, [MAX_RANGE])
        lower = self._edges[:-1]
        row = np.searchsorted(self.row_edges, lower, side="right") - 1
        ok = (row >= 0) & (row < self.rows) & (lower < MAX_RANGE)
        n = self.rows * self.cols
        cell = np.where(ok[:, None], row[:, None] * self.cols + self.beam_col, n)
        spare = np.full((1, N_BEAMS), n)  # below the first edge, or at or past the last
        self._cell = np.concatenate([spare, cell, spare]).reshape(-1)
        self._beam = np.arange(N_BEAMS)

    def __call__(self, ranges: np.ndarray) -> np.ndarray:
        interval = np.searchsorted(self._edges, ranges, side="right")
        cells = np.zeros(self.rows * self.cols + 1, np.float32)
        cells[self._cell[interval * N_BEAMS + self._beam]] = 1.0
        return cells[:-1]


class FastWorld:
    """The numpy backend: the scene as arrays, exact 2-D geometry."""

    name = "fast"

    def __init__(self) -> None:
        self.version = 0
        self._batch = FastBatch([self])

    def build(self, boxes: np.ndarray, circles: np.ndarray, ped_radii: np.ndarray) -> None:
        """Take the static scene and the pedestrians' radii for an episode."""
        self.boxes = boxes
        self.static_circles = circles
        self.ped_radii = np.asarray(ped_radii, float)
        self.version += 1

    def sense(self, pose, peds: np.ndarray) -> tuple[np.ndarray, bool]:
        """The scan at ``pose`` and whether the footprint there overlaps a shape.

        ``peds`` are the pedestrians' centres, ``(n, 2)``.
        """
        ranges, hits = self._batch.sense(np.asarray(pose, float)[None, :3], [peds])
        return ranges[0], bool(hits[0])

    def close(self) -> None:
        """Nothing to release."""


class FastBatch:
    """Several :class:`FastWorld` scenes sensed together, in one set of numpy calls.

    The static shapes of all worlds are concatenated once per episode of any
    of them; only the pedestrians are gathered at every call.
    """

    def __init__(self, worlds) -> None:
        self.worlds = list(worlds)
        self._key = None

    def _gather_static(self) -> None:
        key = tuple((id(w), w.version) for w in self.worlds)
        if key == self._key:
            return
        ws = self.worlds
        ids = np.arange(len(ws))
        boxes = np.concatenate([w.boxes for w in ws])
        self.boxes = _Boxes(boxes)
        self.box_env = np.repeat(ids, [len(w.boxes) for w in ws])
        static = [w.static_circles for w in ws]
        n_static = [len(c) for c in static]
        n_peds = [len(w.ped_radii) for w in ws]
        # Per env: its static circles, then its pedestrians, in one array whose pedestrian
        # centres each call fills in (the rows of env i are _ped_rows[i]).
        self.circle_env = np.repeat(np.repeat(ids, 2), np.ravel([n_static, n_peds], order="F"))
        parts = []
        for c, w in zip(static, ws, strict=True):
            parts += [c, np.column_stack([np.zeros((len(w.ped_radii), 2)), w.ped_radii])]
        self._circles = np.concatenate(parts)
        ends = np.cumsum(np.ravel([n_static, n_peds], order="F"))
        self._ped_rows = [slice(a, b) for a, b in zip(ends[::2], ends[1::2], strict=True)]
        self._key = key

    def sense(self, poses: np.ndarray, peds: list) -> tuple[np.ndarray, np.ndarray]:
        """Scans ``(n, 512)`` and collision verdicts ``(n,)`` for one pose per world."""
        self._gather_static()
        circles = self._circles
        for rows, p in zip(self._ped_rows, peds, strict=True):
            circles[rows, :2] = p
        with np.errstate(divide="ignore", invalid="ignore"):
            ranges, box_gap, circle_gap = _cast(
                poses, self.boxes, self.box_env, circles, self.circle_env
            )
        # Only shapes within the footprint's reach of the centre can overlap it.
        near_b, near_c = box_gap < _REACH, circle_gap < _REACH
        hits = np.zeros(len(poses), bool)
        if np.count_nonzero(near_b) or np.count_nonzero(near_c):
            for i in np.union1d(self.box_env[near_b], self.circle_env[near_c]):
                b = near_b & (self.box_env == i)
                c = near_c & (self.circle_env == i)
                gaps = footprint_clearance(poses[i], self.boxes.array[b], circles[c])
                hits[i] = gaps.min() < 0
        return ranges, hits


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

    def sense(self, pose, peds: np.ndarray) -> tuple[np.ndarray, bool]:
        """The scan by ``rayTestBatch`` and the collision verdict by ``getClosestPoints``."""
        return self.scan(pose, peds), self.collides(pose, peds)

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
