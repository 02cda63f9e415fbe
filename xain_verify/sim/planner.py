"""A privileged planner: the whole world's shortest path, turned into the schema's actions.

Unlike the reactive baseline and the trees, the planner does not read the
observation: it reads the env (:meth:`Planner.scores` takes the env itself),
i.e. the layout's static shapes, the goal, the robot's pose and the
pedestrians' positions and walking directions. It is a *teacher*: it labels
states for the PPO warm start (``teacher = "planner"`` in a training
config) and for M-VIPER (``xain-verify extract --teacher planner``); the
paper's pipeline (PPO expert, M-VIPER tree, check, fix) stays.

Planning, per episode (cached on the layout):

1. the conservative clearance grid of the static shapes
   (:func:`~xain_verify.sim._grid.occupancy`, 5 cm);
2. a cost-to-go field: Dijkstra from the goal over the 8-connected cells
   whose clearance exceeds ``min_clearance`` (scipy's ``csgraph``), each step
   costing its length times ``1 + clearance_weight * shortfall`` where the
   shortfall is how far the clearance falls short of ``preferred_clearance``,
   relative to that band: paths keep off walls when they can, and squeeze
   through a 0.73 m gap when they must.

Acting, per step: every pair of actions (the first held ``first_steps``
steps, the second ``second_steps``; the 6 basic actions, so 36 pairs) is
rolled out with the env's exact unicycle model. A pair costs the field at its
end plus ``heading_weight`` times the angle between the final heading and the
field's steepest descent there (so a rotation towards the path scores better
than a stop, whatever the horizon), plus penalties when the
footprint comes within ``margin`` of a static shape or of a pedestrian at its
predicted position (constant velocity along its walking direction), plus
small ones for stopping and for reversing the direction of a turn (against
dithering). An action's score is minus its best pair's cost; the action is
the best-scoring one. :meth:`log_probs` turns scores into a distribution
(softmax at ``temperature`` m), which is what VIPER's state weights need.

The planner is a heuristic with no guarantee: ``benchmarks/planner.py``
measures its success on the training stages and generated worlds, and its
time per step.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import load_schema
from ._grid import occupancy
from ._scene import ROBOT_LENGTH, ROBOT_WIDTH

__all__ = ["Planner"]

_HALF = np.array([ROBOT_LENGTH / 2, ROBOT_WIDTH / 2])
_RING = np.linspace(-np.pi, np.pi, 16, endpoint=False)
_CACHED = 32  # layouts whose field is kept (more than the envs stepped in lockstep)


class Planner:
    """Shortest path over the static world plus a short look-ahead among predicted pedestrians.

    Parameters
    ----------
    schema : str or Schema
        The actions (``v``, ``w``) and their order; the first ``n_basic``
        are planned with, the others score lowest.
    res : float
        Grid cell (m).
    min_clearance, preferred_clearance, clearance_weight : float
        The field's passable cells and its cost of closeness (see the module docstring).
    first_steps, second_steps : int
        How long each action of a pair is held (0.1 s steps).
    probe, heading_weight : float
        The heading term: the field's descent direction is probed at ``probe``
        m, and a radian off it costs ``heading_weight`` m.
    margin, pedestrian_margin : float
        Metres (see the module docstring).
    temperature : float
        Softmax temperature of :meth:`log_probs` (m of cost).
    n_basic : int
        Actions planned with (the schema's first six: no slow variants).

    Examples
    --------
    >>> from xain_verify.sim import CrowdNavEnv
    >>> env = CrowdNavEnv(scenario="stage2")
    >>> _ = env.reset(seed=0)
    >>> planner = Planner()
    >>> 0 <= planner.act(env) < 6
    True
    """

    privileged = True

    def __init__(
        self,
        *,
        schema="crowdnav",
        res: float = 0.05,
        min_clearance: float = 0.26,
        preferred_clearance: float = 0.6,
        clearance_weight: float = 3.0,
        first_steps: int = 3,
        second_steps: int = 5,
        probe: float = 0.15,
        heading_weight: float = 0.3,
        margin: float = 0.04,
        pedestrian_margin: float = 0.35,
        temperature: float = 0.05,
        n_basic: int = 6,
    ) -> None:
        self.schema = load_schema(schema)
        self.res = res
        self.min_clearance = min_clearance
        self.preferred_clearance = preferred_clearance
        self.clearance_weight = clearance_weight
        self.first_steps, self.second_steps = first_steps, second_steps
        self.probe, self.heading_weight, self.margin = probe, heading_weight, margin
        self.pedestrian_margin = pedestrian_margin
        self.temperature = temperature
        actions = self.schema.actions
        self.n_actions = len(actions)
        self.n_basic = min(n_basic, self.n_actions)
        self._v = np.array([a.v for a in actions[: self.n_basic]], float)
        self._w = np.array([a.w for a in actions[: self.n_basic]], float)
        self._stop = self.schema.action_index("stop")
        signs = np.sign(self._w)
        self._turn = {i: signs[i] for i in range(self.n_basic)}
        # (layout, field) of the last _CACHED layouts, by identity: rollouts step
        # n envs in lockstep and label each in turn, so a one-layout cache missed
        # on every call and rebuilt the field (17-94 ms) at every step.
        self._cache: list[tuple] = []

    # -- the field --------------------------------------------------------------------------------

    def field(self, layout, arena) -> tuple:
        """``(grid, cost_to_go)`` of a layout (cached for the last 32 layouts)."""
        for cached, value in self._cache:
            if cached is layout:
                return value
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        grid = occupancy(layout.boxes, layout.circles, arena, res=self.res)
        c = grid.clearance
        ny, nx = c.shape
        ok = c > self.min_clearance
        band = max(self.preferred_clearance - self.min_clearance, 1e-6)
        factor = 1.0 + self.clearance_weight * np.clip(
            (self.preferred_clearance - c) / band, 0.0, 1.0
        )
        index = np.arange(ny * nx).reshape(ny, nx)
        rows, cols, weights = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            r0, r1 = max(0, -dr), ny - max(0, dr)
            c0, c1 = max(0, -dc), nx - max(0, dc)
            a = (slice(r0, r1), slice(c0, c1))
            b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
            both = ok[a] & ok[b]
            length = self.res * math.hypot(dr, dc)
            rows.append(index[a][both])
            cols.append(index[b][both])
            weights.append((length * (factor[a] + factor[b]) / 2)[both])
        graph = coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
            shape=(ny * nx, ny * nx),
        ).tocsr()
        goal = self._nearest_ok(grid, ok, layout.goal)
        cost = dijkstra(graph, directed=False, indices=goal).reshape(ny, nx)
        # Cells off the passable set (too close to a shape, or cut off from the goal
        # by the conservative grid) take their nearest reached cell's cost plus a
        # steep slope, so that the robot is led out of a tight spot, never left flat.
        reached = np.isfinite(cost)
        if reached.any() and not reached.all():
            from scipy import ndimage

            dist, (ri, ci) = ndimage.distance_transform_edt(~reached, return_indices=True)
            cost = np.where(reached, cost, cost[ri, ci] + 5.0 * self.res * dist)
        self._cache = [(layout, (grid, cost)), *self._cache[: _CACHED - 1]]
        return grid, cost

    @staticmethod
    def _nearest_ok(grid, ok, xy) -> int:
        """Index of the passable cell nearest ``xy`` (the goal's own cell when it is passable)."""
        nx = ok.shape[1]
        row, col = grid.cell(xy)
        if ok[row, col]:
            return row * nx + col
        rr, cc = np.nonzero(ok)
        if not len(rr):
            return row * nx + col
        k = int(np.argmin((rr - row) ** 2 + (cc - col) ** 2))
        return int(rr[k] * nx + cc[k])

    # -- acting -----------------------------------------------------------------------------------

    def scores(self, env) -> np.ndarray:
        """Score of every action of the env's action set in its current state (higher is better)."""
        base = getattr(env, "unwrapped", env)
        layout = base.layout
        grid, cost = self.field(layout, base.arena)
        pose = np.asarray(base._pose, float)
        peds = base._pedestrian_poses()
        speeds = np.asarray(layout.speeds, float)[: len(peds)]
        radii = np.asarray(layout.radii, float)[: len(peds)]
        prev = int(base._prev_action)
        dt = float(base.dt)
        n, k1, k2 = self.n_basic, self.first_steps, self.second_steps
        # Poses of the 36 pairs at every step: (n * n, k1 + k2, 3).
        first = _unroll(pose[None], self._v, self._w, dt, k1)  # (n, k1, 3)
        second = _unroll(first[:, -1], self._v, self._w, dt, k2)  # (n, n, k2, 3) as (n*n, k2, 3)
        path = np.concatenate(
            [np.repeat(first, n, axis=0), second.reshape(n * n, k2, 3)], axis=1
        )  # pair (i, j) is row i * n + j
        end = path[:, -1]
        v_end = _lookup(grid, cost, end[:, :2])
        # The heading term: the angle to the field's steepest descent at the end point
        # (probed 16 ways at ``probe`` m, less than the inflated wall, so never across
        # one), at ``heading_weight`` m per radian.
        ring = self.probe * np.column_stack([np.cos(_RING), np.sin(_RING)])
        probes = _lookup(grid, cost, (end[:, None, :2] + ring[None]).reshape(-1, 2))
        best_dir = _RING[np.argmin(probes.reshape(len(end), -1), axis=1)]
        off = np.abs((end[:, 2] - best_dir + np.pi) % (2 * np.pi) - np.pi)
        total = v_end + self.heading_weight * off
        # A pair that reaches the goal ends the episode there: the sooner the better.
        tol = float(getattr(base, "goal_tolerance", 0.3)) * 0.9
        reached = np.hypot(*(path[:, :, :2] - layout.goal).transpose(2, 0, 1)) <= tol
        when = np.where(reached.any(axis=1), reached.argmax(axis=1), -1)
        total = np.where(when >= 0, -1.0 + 0.01 * when, total)
        # Static shapes near the robot: the exact footprint gap at every step.
        reach = 2.5
        boxes, circles = layout.boxes, layout.circles
        if len(circles):
            circles = circles[np.hypot(*(circles[:, :2] - pose[:2]).T) - circles[:, 2] < reach]
        if len(boxes):
            near = np.hypot(*(boxes[:, :2] - pose[:2]).T) - np.hypot(boxes[:, 2], boxes[:, 3])
            boxes = boxes[near < reach]
        flat = path.reshape(-1, 3)
        gap = _footprint_gaps(flat, boxes, circles).reshape(len(path), -1).min(axis=1)
        total = total + np.where(gap < self.margin, 1e3, 0.0)
        total = total + 2.0 * np.clip(0.15 - gap, 0.0, None)
        if len(peds):
            steps = np.arange(1, k1 + k2 + 1) * dt  # (K,)
            vel = speeds[:, None] * np.column_stack([np.cos(peds[:, 2]), np.sin(peds[:, 2])])
            moving = speeds > 0
            vel[~moving] = 0.0
            future = peds[None, :, :2] + steps[:, None, None] * vel[None]  # (K, P, 2)
            pg = _footprint_circle_gaps(path, future, radii)  # (pairs, K)
            worst = pg.min(axis=1)
            total = total + np.where(worst < 0.02, 1e3, 0.0)
            total = total + 3.0 * np.clip(self.pedestrian_margin - worst, 0.0, None)
        # Small preferences against freezing and against reversing a turn.
        act_cost = np.zeros(n)
        act_cost[self._stop] += 0.05
        if prev < n and self._turn[prev] != 0:
            for i in range(n):
                if self._turn[i] == -self._turn[prev] and self._v[i] == 0:
                    act_cost[i] += 0.1
        best = total.reshape(n, n).min(axis=1) + act_cost
        # One score per action of the env's set; those not planned with (slow
        # variants) tie with the worst, so that max - min is the planned actions'.
        n_env = int(getattr(getattr(base, "action_space", None), "n", self.n_actions))
        out = np.full(n_env, -best.max())
        out[: min(n, n_env)] = -best[:n_env]
        return out

    def log_probs(self, env) -> np.ndarray:
        """``log softmax(scores / temperature)`` over the env's actions."""
        s = self.scores(env) / self.temperature
        s = s - s.max()
        return s - np.log(np.exp(s).sum())

    def act(self, env) -> int:
        """The best-scoring action in the env's current state."""
        return int(np.argmax(self.scores(env)))


def _unroll(poses: np.ndarray, v, w, dt: float, k: int) -> np.ndarray:
    """Poses after each of ``k`` steps of every action from every pose.

    ``poses`` (m, 3) -> (m * n, k, 3) (pose-major), or for m == 1, (n, k, 3).
    The exact unicycle arc of the env's ``_move_robot``.
    """
    m, n = len(poses), len(v)
    x = np.repeat(poses[:, 0], n)
    y = np.repeat(poses[:, 1], n)
    th = np.repeat(poses[:, 2], n)
    vv, ww = np.tile(v, m), np.tile(w, m)
    out = np.empty((m * n, k, 3))
    straight = ww == 0.0
    safe_w = np.where(straight, 1.0, ww)
    for s in range(k):
        th1 = th + ww * dt
        x = np.where(
            straight, x + vv * dt * np.cos(th), x + vv / safe_w * (np.sin(th1) - np.sin(th))
        )
        y = np.where(
            straight, y + vv * dt * np.sin(th), y - vv / safe_w * (np.cos(th1) - np.cos(th))
        )
        th = (th1 + np.pi) % (2 * np.pi) - np.pi
        out[:, s, 0], out[:, s, 1], out[:, s, 2] = x, y, th
    return out


def _lookup(grid, cost: np.ndarray, xy: np.ndarray) -> np.ndarray:
    ny, nx = cost.shape
    col = np.rint((xy[:, 0] - grid.origin[0]) / grid.res).astype(int)
    row = np.rint((xy[:, 1] - grid.origin[1]) / grid.res).astype(int)
    inside = (col >= 0) & (col < nx) & (row >= 0) & (row < ny)
    out = np.full(len(xy), np.inf)
    out[inside] = cost[row[inside], col[inside]]
    return out


def _footprint_gaps(poses: np.ndarray, boxes: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Smallest gap between the footprint at each pose (k, 3) and the shapes: (k,).

    The rule of :func:`~xain_verify.sim._scene.footprint_clearance`, for many poses at once.
    """
    k = len(poses)
    best = np.full(k, np.inf)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x, y = poses[:, 0:1], poses[:, 1:2]
    if len(circles):
        rx, ry = circles[:, 0] - x, circles[:, 1] - y
        qx = np.abs(rx * c + ry * s) - _HALF[0]
        qy = np.abs(-rx * s + ry * c) - _HALF[1]
        d = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
        best = np.minimum(best, (d - circles[:, 2]).min(axis=1))
    if len(boxes):
        dx, dy = boxes[:, 0] - x, boxes[:, 1] - y  # (k, n)
        bc, bs = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
        gaps = []
        for ax, ay in ((c, s), (-s, c), (bc[None], bs[None]), (-bs[None], bc[None])):
            robot_r = _HALF[0] * np.abs(ax * c + ay * s) + _HALF[1] * np.abs(-ax * s + ay * c)
            box_r = boxes[:, 2] * np.abs(ax * bc + ay * bs) + boxes[:, 3] * np.abs(
                -ax * bs + ay * bc
            )
            gaps.append(np.abs(ax * dx + ay * dy) - robot_r - box_r)
        best = np.minimum(best, np.max(gaps, axis=0).min(axis=1))
    return best


def _footprint_circle_gaps(path: np.ndarray, centres: np.ndarray, radii) -> np.ndarray:
    """Gap between the footprint along ``path`` (pairs, K, 3) and circles moving
    through ``centres`` (K, P, 2): the smallest over the circles, (pairs, K)."""
    c, s = np.cos(path[..., 2])[..., None], np.sin(path[..., 2])[..., None]
    rx = centres[None, :, :, 0] - path[..., 0:1]
    ry = centres[None, :, :, 1] - path[..., 1:2]
    qx = np.abs(rx * c + ry * s) - _HALF[0]
    qy = np.abs(-rx * s + ry * c) - _HALF[1]
    d = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
    return (d - np.asarray(radii)[None, None, :]).min(axis=2)
