"""The grid cells a robot's footprint sweeps, per action: a sound over-approximation.

Frame: the robot's pose at ``t``, ``x`` along the heading, ``y`` to the left;
the lidar and the grid are centred on the pose. The footprint is the schema's
``length_m x width_m`` rectangle centred on the pose (the schema's ``[robot]``
table, :class:`~xain_verify.model._schema.Robot`).
Action ``(v, w)`` held for ``s`` seconds moves it along the unicycle arc
``theta = w s``, ``x = v/w sin(w s)``, ``y = v/w (1 - cos(w s))`` (a line
when ``w = 0``), exactly as the envs integrate it.

What is computed
----------------
For every lidar beam ``i`` (direction ``phi_i``; the grid's sector of a hit is
the sector of its beam) the interval of ranges ``[lo_i, R_i]``:

- ``lo_i``: where the beam leaves the footprint at ``t`` (a hit closer than
  that is inside the robot: it has already collided);
- ``R_i``: an upper bound on the farthest range at which the beam meets the
  footprint at any time in ``[0, horizon]``, inflated by ``margin``.

A beam whose sweep does not reach ``TOLERANCE_M`` (0.1 mm) beyond
``lo_i`` sweeps nothing new (it runs along a side that slides over itself).
The action's cell set is every ``(row, sector of beam i)`` whose ring
``[edge_r, edge_r+1)`` meets ``[lo_i, R_i]``, over every beam.

Why it is sound
---------------
- *The bound*: the horizon is cut into steps short enough that every point of
  the body moves, between two step ends, along a circular arc that stays
  within ``eps`` of its chord (the arc's sagitta, ``eps <= TOLERANCE_M / 10``;
  0 on a straight line). The chord lies in the convex hull of the two end
  footprints, so the footprint over the whole step lies in that hull grown by
  ``eps`` (and by ``margin``): each hull edge is pushed out by
  ``eps + margin``, and the ray's exit from that polygon is exact
  (Cyrus-Beck clipping). ``R_i`` is the largest exit over the steps.
- *Occlusion*: an obstacle that enters the swept region where beam ``i``
  crosses it at range ``rho`` makes the beam's first hit ``h <= rho``, and
  ``h >= lo_i`` unless the robot is already in collision. So the hit lies in
  ``[lo_i, R_i]``: the cells between the body and the far end of the sweep are
  all in the set, not only the cells where the swept region is.
- *Beams*: a hit is binned by its beam's sector, so the beams themselves, not
  the sectors' continuous angles, decide the sector: no rounding at sector
  edges. An obstacle no beam meets inside the swept region (thinner than the
  beams' spacing, 0.47 degrees: 4 mm at 0.5 m) is not seen, here as in
  every spec over the grid.

What it does not cover: the part of the sweep outside the field of view
(behind the robot, beyond ``col_edges_deg``), which no grid cell sees
(:attr:`SweptCells.unobserved` says whether the action sweeps there), and
obstacles that move (a pedestrian walking into the robot's path after ``t``).

``tests/specgen/test_footprint.py`` moves the real footprint along each arc in
the fast backend and checks that every cell a touched post lights is in the
set, and counts the over-approximated cells (:attr:`SweptCells.touched`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from .._limits import MAX_HORIZON_STEPS, MAX_MARGIN_M
from ..exceptions import InputError

__all__ = ["TOLERANCE_M", "SweptCells", "beam_angles", "footprint_cells", "swept_ranges"]

#: A sweep that reaches less than this beyond the footprint at t sweeps nothing (m):
#: an intrusion of a tenth of a millimetre is below any lidar's resolution.
TOLERANCE_M = 1e-4
#: Largest horizon, in control periods (the steps cost grows with it).
#: Largest margin (m).
_N_BEAMS = 512
_FOV_DEG = 120.0


def beam_angles() -> np.ndarray:
    """The lidar's beam directions (rad, + is to the left), as the envs' lidar casts them.

    Kept equal to :data:`xain_verify.sim.scene.BEAM_ANGLES` by a test: the core
    (spec generation) does not import the simulator.
    """
    return np.deg2rad(-_FOV_DEG + np.arange(_N_BEAMS) * 2 * _FOV_DEG / (_N_BEAMS - 1))


@dataclass(frozen=True)
class SweptCells:
    """The cells one action's footprint sweeps within the horizon.

    Attributes
    ----------
    action : str
    cells : frozenset of (row, col)
        The sound over-approximation (see the module docstring).
    touched : frozenset of (row, col)
        Cells that a dense sample of the real sweep provably reaches (a beam
        point inside the footprint at a sampled time, beyond the footprint at
        t): an inner estimate; ``cells - touched`` is what is over-approximated.
    unobserved : bool
        The action also sweeps outside the grid's field of view (unseen).
    """

    action: str
    cells: frozenset
    touched: frozenset
    unobserved: bool

    @property
    def over_approximated(self) -> frozenset:
        return self.cells - self.touched


def _check_number(name: str, value, *, low: float, high: float, strict: bool) -> float:
    ok = (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and (low < value if strict else low <= value)
        and value <= high
    )
    if not ok:
        side = "(" if strict else "["
        raise InputError(
            f"{name} must be a finite number in {side}{low:g}, {high:g}], got {value!r}"
        )
    return float(value)


def _poses(v: float, w: float, s: np.ndarray) -> np.ndarray:
    """``(n, 3)`` poses ``x, y, theta`` after holding ``(v, w)`` for each time ``s``."""
    if w == 0.0:
        return np.stack([v * s, np.zeros_like(s), np.zeros_like(s)], axis=1)
    th = w * s
    return np.stack([v / w * np.sin(th), v / w * (1.0 - np.cos(th)), th], axis=1)


def _corners(poses: np.ndarray, half_l: float, half_w: float) -> np.ndarray:
    """``(n, 4, 2)`` footprint corners at each pose."""
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * [half_l, half_w]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = poses[:, None, 0] + c[:, None] * local[:, 0] - s[:, None] * local[:, 1]
    y = poses[:, None, 1] + s[:, None] * local[:, 0] + c[:, None] * local[:, 1]
    return np.stack([x, y], axis=2)


def _exit_distances(directions: np.ndarray, normals: np.ndarray, offsets: np.ndarray):
    """Exit range of each ray from the origin through each convex polygon ``n . q <= b``.

    ``directions`` ``(m, 2)`` unit vectors, ``normals`` ``(k, e, 2)``, ``offsets``
    ``(k, e)``. Returns ``(k, m)``: the largest ``t >= 0`` with ``t d`` in the
    polygon, or ``-inf`` where the ray misses it.
    """
    nd = np.einsum("ked,md->kem", normals, directions)
    b = offsets[:, :, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = b / nd
    t_exit = np.where(nd > 0, ratio, np.inf).min(axis=1)
    t_enter = np.maximum(np.where(nd < 0, ratio, -np.inf).max(axis=1), 0.0)
    parallel_out = ((nd == 0) & (b < 0)).any(axis=1)
    hit = (t_enter <= t_exit) & ~parallel_out
    return np.where(hit, t_exit, -np.inf)


def _half_planes(corners: np.ndarray, grow: np.ndarray):
    """Outward unit normals and offsets of the convex hull of each row of points,
    each edge pushed out by ``grow[k]``; padded to 8 edges by repetition."""
    k = len(corners)
    normals = np.empty((k, 8, 2))
    offsets = np.empty((k, 8))
    for i, pts in enumerate(corners):
        hull = ConvexHull(pts)
        eq = hull.equations  # rows (nx, ny, c) with n . q + c <= 0 inside, |n| = 1
        n = len(eq)
        normals[i, :n], offsets[i, :n] = eq[:, :2], -eq[:, 2] + grow[i]
        normals[i, n:], offsets[i, n:] = eq[-1, :2], -eq[-1, 2] + grow[i]
    return normals, offsets


def swept_ranges(
    robot, v: float, w: float, *, horizon: float, margin: float, directions: np.ndarray
):
    """Per ray direction, ``(lo, R)``: the footprint's exit at t and a sound upper
    bound on the farthest range it meets within ``horizon`` (see the module docstring)."""
    half_l, half_w = robot.length_m / 2, robot.width_m / 2
    d = np.stack([np.cos(directions), np.sin(directions)], axis=1)
    with np.errstate(divide="ignore"):
        lo = np.minimum(half_l / np.abs(d[:, 0]), half_w / np.abs(d[:, 1]))
    if v == 0.0 and w == 0.0:
        return lo, lo.copy()  # standing still sweeps nothing
    r_max = math.hypot(half_l, half_w)
    eps_max = TOLERANCE_M / 10
    if w == 0.0:
        steps = 1  # a translation: the hull of the two ends is exactly the sweep
        eps = 0.0
    else:
        radius = abs(v / w) + r_max  # farthest a body point is from the turning centre
        # sagitta radius * (1 - cos(|w| ds / 2)) <= eps_max
        ds = 2 * math.acos(max(-1.0, 1 - eps_max / radius)) / abs(w)
        steps = max(1, math.ceil(horizon / ds))
        dth = abs(w) * horizon / steps / 2
        eps = radius * (1 - math.cos(dth)) + 1e-15
    s = np.linspace(0.0, horizon, steps + 1)
    corners = _corners(_poses(v, w, s), half_l, half_w)
    pairs = np.concatenate([corners[:-1], corners[1:]], axis=1)  # (steps, 8, 2)
    normals, offsets = _half_planes(pairs, np.full(steps, eps + margin))
    reach = np.full(len(d), -np.inf)
    for chunk in range(0, steps, 256):  # bounded memory for long horizons
        t = _exit_distances(d, normals[chunk : chunk + 256], offsets[chunk : chunk + 256])
        reach = np.maximum(reach, t.max(axis=0))
    return lo, reach


def _cells_of(lo, reach, beam_col, row_edges) -> set:
    out = set()
    edges = np.asarray(row_edges, float)
    for i in np.flatnonzero(reach > lo + TOLERANCE_M):
        rows = np.flatnonzero((reach[i] >= edges[:-1]) & (lo[i] < edges[1:]))
        out.update((int(r), int(beam_col[i])) for r in rows)
    return out


def _touched(robot, v, w, horizon, angles, beam_col, row_edges, *, samples=40) -> set:
    """Cells a dense sample of the real sweep reaches: on each beam, the points
    inside the footprint at a sampled time and beyond the footprint at t."""
    half_l, half_w = robot.length_m / 2, robot.width_m / 2
    edges = np.asarray(row_edges, float)
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    with np.errstate(divide="ignore"):
        lo = np.minimum(half_l / np.abs(d[:, 0]), half_w / np.abs(d[:, 1]))
    # Ranges out to the farthest a body point gets (the sweep reaches no farther).
    far = min(edges[-1], math.hypot(half_l, half_w) + (abs(v) + 1e-9) * horizon + 1e-3)
    rho = np.arange(edges[0], far, 0.002)  # 2 mm apart
    row = np.searchsorted(edges, rho, side="right") - 1
    n_rows, n_cols = len(edges) - 1, int(beam_col.max()) + 1
    hit = np.zeros((n_rows + 1, n_cols), bool)  # the extra row: beyond the last edge
    px0, py0 = rho[None, :] * d[:, :1], rho[None, :] * d[:, 1:]
    beyond = rho[None, :] > lo[:, None] + TOLERANCE_M
    cols = np.broadcast_to(beam_col[:, None], px0.shape)
    rows = np.broadcast_to(np.minimum(row, n_rows)[None, :], px0.shape)
    for x, y, th in _poses(v, w, np.linspace(0.0, horizon, samples + 1))[1:]:
        c, s = math.cos(th), math.sin(th)
        px, py = px0 - x, py0 - y
        inside = (np.abs(px * c + py * s) < half_l) & (np.abs(-px * s + py * c) < half_w)
        inside &= beyond
        hit[rows[inside], cols[inside]] = True
    return {(int(r), int(c)) for r, c in zip(*np.nonzero(hit[:n_rows]), strict=True)}


def footprint_cells(
    schema, *, horizon: float | None = None, margin: float = 0.0, touched: bool = True
) -> list[SweptCells]:
    """The cells each action's footprint sweeps within ``horizon`` seconds.

    Parameters
    ----------
    schema : Schema
        Needs a ``[robot]`` table and a grid whose sectors lie within the
        lidar's +-120 degree field of view.
    horizon : float, optional
        Seconds the action is held; default: the schema's control period (the
        step the tree decides). At most 100 control periods.
    margin : float
        Metres of clearance kept around the footprint while it moves (0 to 1).
    touched : bool
        Also compute the inner estimate :attr:`SweptCells.touched` (slower).

    Returns
    -------
    list of SweptCells
        In the schema's action order.

    Examples
    --------
    >>> from xain_verify.model import load_schema
    >>> swept = footprint_cells(load_schema("crowdnav"), touched=False)
    >>> sorted(next(s for s in swept if s.action == "forward").cells)[:3]
    [(0, 3), (0, 4), (0, 5)]
    >>> next(s for s in swept if s.action == "stop").cells
    frozenset()
    """
    robot = schema.robot
    if robot is None:
        raise InputError(
            f"schema {schema.name!r} has no robot geometry",
            path=schema.source,
            fix="add a [robot] table with length_m, width_m and control_period_s",
        )
    grid = schema.grid
    if grid is None:
        raise InputError(f"schema {schema.name!r} has no occupancy grid", path=schema.source)
    period = robot.control_period_s
    if horizon is None:
        horizon = period
    horizon = _check_number(
        "the horizon (s)", horizon, low=0.0, high=MAX_HORIZON_STEPS * period, strict=True
    )
    margin = _check_number("the margin (m)", margin, low=0.0, high=MAX_MARGIN_M, strict=False)
    angles = beam_angles()
    col_edges = np.asarray(grid.col_edges_deg, float)
    if col_edges[0] < -_FOV_DEG or col_edges[-1] > _FOV_DEG:
        raise InputError(
            f"schema {schema.name!r}: the grid's sectors reach beyond the lidar's "
            f"+-{_FOV_DEG:g} degrees",
            path=schema.source,
        )
    beam_col = np.clip(
        np.searchsorted(col_edges, np.rad2deg(angles), side="right") - 1, 0, grid.cols - 1
    )
    # Beams outside the grid's sectors light nothing; directions behind are never seen.
    seen = (np.rad2deg(angles) >= col_edges[0]) & (np.rad2deg(angles) <= col_edges[-1])
    behind = np.deg2rad(np.arange(-180.0, 180.0, 0.5))
    behind = behind[np.abs(behind) > np.deg2rad(_FOV_DEG)]
    out = []
    for a in schema.actions:
        lo, reach = swept_ranges(
            robot, a.v, a.w, horizon=horizon, margin=margin, directions=angles[seen]
        )
        cells = _cells_of(lo, reach, beam_col[seen], grid.row_edges_m)
        blo, breach = swept_ranges(
            robot, a.v, a.w, horizon=horizon, margin=margin, directions=behind
        )
        inner = (
            _touched(robot, a.v, a.w, horizon, angles[seen], beam_col[seen], grid.row_edges_m)
            if touched and (a.v or a.w)
            else set()
        )
        out.append(
            SweptCells(
                action=a.name,
                cells=frozenset(cells),
                touched=frozenset(inner & cells),
                unobserved=bool((breach > blo + TOLERANCE_M).any()),
            )
        )
    return out
