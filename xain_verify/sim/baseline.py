"""A built-in reactive controller, so that evaluation works before any training.

It reads only the 213-feature observation (like a tree or an expert), so it
goes through exactly the same evaluation path.
"""

from __future__ import annotations

import numpy as np

from ..model import load_schema

__all__ = ["ReactiveController"]


class ReactiveController:
    """Goal seeking with obstacle avoidance on the occupancy grid at ``t``.

    Rules, first match wins:

    0. With ``stop_within`` set and the target nearer than that: turn on the
       spot towards it if its bearing exceeds ``steer``, else stop (a follower
       keeps its distance; 0, the default, disables the rule).
    1. If an occupied cell lies in the corridor ahead (centre within
       ``corridor`` m of the heading line and less than ``lookahead`` m
       ahead), rotate on the spot: in the same direction as the previous step
       if it was a rotation (hysteresis, against dithering), else towards
       the side with fewer occupied cells, towards the goal on a tie.
    2. If the goal bearing exceeds ``steer`` rad and no cell on the goal's
       side is occupied within ``lookahead`` m, turn towards it: on the spot
       beyond ``turn_on_spot`` rad or within one turning radius of the goal
       (an arc would orbit it), else while driving forward.
    3. Drive straight forward (which follows an obstacle on the goal's side).

    Parameters
    ----------
    lookahead, corridor : float
        Size (m) of the corridor ahead that must be free to drive.
    steer, turn_on_spot : float
        Bearing thresholds (rad).
    schema : str or Schema
        The observation layout: an env's ``schema``, with the target's
        distance and bearing as features 0 and 1 and the previous action as
        feature 2 (the XAI-N layout every :class:`~xain_verify.sim._core.NavEnv`
        has). Use an env's :meth:`~xain_verify.sim._core.NavEnv.baseline`.
    stop_within : float
        Distance (m) of rule 0.

    Notes
    -----
    A purely reactive rule with no memory beyond the previous action: it gets
    round convex obstacles but can dither in front of walls, which is what the
    oscillation and freezing metrics are for.
    """

    def __init__(
        self,
        *,
        lookahead: float = 1.0,
        corridor: float = 0.4,
        steer: float = 0.25,
        turn_on_spot: float = 1.6,
        schema,
        stop_within: float = 0.0,
    ) -> None:
        self.schema = schema = load_schema(schema)
        self.stop_within = stop_within
        grid = schema.grid
        r = np.asarray(grid.row_edges_m)
        a = np.deg2rad(np.asarray(grid.col_edges_deg))
        # Cell centres in the robot frame, (rows, cols).
        mid_r = ((r[:-1] + r[1:]) / 2)[:, None]
        mid_a = ((a[:-1] + a[1:]) / 2)[None, :]
        ahead, lateral = mid_r * np.cos(mid_a), mid_r * np.sin(mid_a)
        self._corridor = ((np.abs(lateral) < corridor) & (ahead > 0) & (ahead < lookahead)).ravel()
        near = np.broadcast_to(mid_r < lookahead, lateral.shape)
        self._near_left = (near & (lateral > 0)).ravel()
        self._near_right = (near & (lateral < 0)).ravel()
        self._left_half = np.broadcast_to(lateral > 0, lateral.shape).ravel()
        self._cells = grid.indices(0).ravel()
        self.steer, self.turn_on_spot = steer, turn_on_spot
        act = schema.action_index
        self._a = {
            n: act(n)
            for n in ("forward-left", "rotate-left", "forward", "forward-right", "rotate-right")
        }
        self._dist, self._bearing = 0, 1
        self._stop = act("stop")
        forward_left = schema.actions[self._a["forward-left"]]
        self.turn_radius = forward_left.v / forward_left.w
        self._prev = 2

    def predict(self, obs_batch) -> np.ndarray:
        """Action index for each observation, shape ``(n,)``."""
        obs = np.atleast_2d(np.asarray(obs_batch, dtype=np.float64))
        return np.array([self._act(o) for o in obs], dtype=np.int64)

    def _act(self, o: np.ndarray) -> int:
        a = self._a
        occ = o[self._cells] > 0.5
        bearing = o[self._bearing]
        prev = int(o[self._prev])
        if o[self._dist] < self.stop_within:
            if abs(bearing) > self.steer:
                return a["rotate-left"] if bearing > 0 else a["rotate-right"]
            return self._stop
        if occ[self._corridor].any():
            if prev in (a["rotate-left"], a["rotate-right"]):
                return prev
            left, right = occ[self._left_half].sum(), occ[~self._left_half].sum()
            if left == right:
                return a["rotate-left"] if bearing >= 0 else a["rotate-right"]
            return a["rotate-left"] if left < right else a["rotate-right"]
        # Turn towards the goal only if that side is free; else keep following the obstacle.
        # Near the goal, arcs (radius v / w = 1 m) would orbit it: turn on the spot instead.
        on_spot = abs(bearing) > self.turn_on_spot or o[self._dist] < self.turn_radius
        if bearing > self.steer and not occ[self._near_left].any():
            return a["rotate-left"] if on_spot else a["forward-left"]
        if bearing < -self.steer and not occ[self._near_right].any():
            return a["rotate-right"] if on_spot else a["forward-right"]
        return a["forward"]
