"""The generated footprint cells contain every cell the simulated footprint touches.

The real footprint (the sim's ``footprint_clearance``) moves along each
action's arc; thin posts around the robot that it hits within the horizon are
seen from the start pose by the backend's lidar (fast; pybullet, the
reference, in the slow suite), folded into the grid by
the env's own ``GridFolder``. Every cell lit by a beam whose hit point the
footprint sweeps must be in the generated set: that is the
cell the spec reads.
"""

import math

import numpy as np
import pytest

from xain_verify.model import load_schema
from xain_verify.sim._core import NavEnv
from xain_verify.sim._lidar import BEAM_ANGLES, GridFolder, make_world
from xain_verify.sim._scene import ROBOT_LENGTH, ROBOT_WIDTH, footprint_clearance
from xain_verify.specgen import beam_angles, footprint_cells
from xain_verify.specgen._footprint import _poses


def test_schema_robot_is_the_sim_robot():
    for name in ("crowdnav", "warehouse"):
        robot = load_schema(name).robot
        assert (robot.length_m, robot.width_m) == (ROBOT_LENGTH, ROBOT_WIDTH)
        assert robot.control_period_s == NavEnv.dt
    np.testing.assert_array_equal(beam_angles(), BEAM_ANGLES)


def _posts(rng, n):
    """Thin posts (radius 5 mm to 5 cm) around the robot, none touching it at t."""
    xy = rng.uniform(-0.7, 0.7, size=(4 * n, 2))
    r = rng.uniform(0.005, 0.05, size=(4 * n, 1))
    posts = np.hstack([xy, r])
    free = footprint_clearance((0.0, 0.0, 0.0), np.zeros((0, 5)), posts) > 1e-3
    return posts[free][:n]


def _inside_any(poses, pts):
    """Which points lie strictly inside the footprint at some of the poses."""
    dx = pts[None, :, 0] - poses[:, None, 0]
    dy = pts[None, :, 1] - poses[:, None, 1]
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    along, across = dx * c + dy * s, -dx * s + dy * c
    return ((np.abs(along) < ROBOT_LENGTH / 2) & (np.abs(across) < ROBOT_WIDTH / 2)).any(0)


@pytest.mark.parametrize(
    "backend, horizon",
    [
        ("fast", None),
        ("fast", 0.4),
        pytest.param("pybullet", None, marks=pytest.mark.slow),
    ],
)
def test_generated_cells_contain_every_touched_cell(backend, horizon):
    schema = load_schema("crowdnav")
    swept = footprint_cells(schema, horizon=horizon)
    period = schema.robot.control_period_s
    H = period if horizon is None else horizon
    rng = np.random.default_rng(2112)
    posts = _posts(rng, 1500)
    world, folder = make_world(backend), GridFolder(schema.grid)
    grid = schema.grid
    # Each post alone, seen from the start pose: its beams' hit points and lit cells.
    hits = []
    for post in posts:
        world.build(np.zeros((0, 5)), post[None], np.zeros(0))
        ranges, _ = world.sense((0.0, 0.0, 0.0), np.zeros((0, 2)))
        hits.append(ranges)
    world.close()
    hits = np.array(hits)  # (posts, beams)
    lit = np.array([folder(h) for h in hits]).reshape(len(posts), grid.rows, grid.cols)
    beam_col = np.clip(
        np.searchsorted(grid.col_edges_deg, np.rad2deg(BEAM_ANGLES), side="right") - 1,
        0,
        grid.cols - 1,
    )
    edges = np.asarray(grid.row_edges_m)
    seen_hit = 0
    for a, s in zip(schema.actions, swept, strict=True):
        poses = _poses(a.v, a.w, np.linspace(0.0, H, 400))
        gaps = np.array([footprint_clearance(p, np.zeros((0, 5)), posts) for p in poses])
        hit = (gaps < 0).any(axis=0)
        if a.v == 0 and a.w == 0:
            assert not hit.any() and not s.cells
            continue
        assert hit.any(), a.name
        for k in np.flatnonzero(hit):
            on = {(r, c) for r, c in zip(*np.nonzero(lit[k]), strict=True)}
            if not on:
                continue  # the post is behind the field of view
            # Beams whose hit point the footprint sweeps light cells of the set. (A
            # post the robot hits only behind the field of view, e.g. with a rear corner
            # while turning, may light other cells: that part is unobserved.)
            b = np.flatnonzero(hits[k] < edges[-1])
            pts = hits[k][b, None] * np.stack([np.cos(BEAM_ANGLES[b]), np.sin(BEAM_ANGLES[b])], 1)
            swept_beam = _inside_any(poses, pts)
            rows = np.searchsorted(edges, hits[k][b[swept_beam]], side="right") - 1
            for row, col in zip(rows.tolist(), beam_col[b[swept_beam]].tolist(), strict=True):
                assert (row, col) in s.cells, (a.name, posts[k], row, col)
            seen_hit += int(swept_beam.sum())
        # The inner estimate is inside the set; the rest is the over-approximation.
        assert s.touched <= s.cells
    assert seen_hit > 1000  # swept beam hits checked


def test_bad_horizon_and_missing_geometry(tmp_path):
    from xain_verify.exceptions import InputError

    schema = load_schema("crowdnav")
    for bad in (0, -1, math.inf, math.nan, 1e9, True):
        with pytest.raises(InputError, match="horizon"):
            footprint_cells(schema, horizon=bad, touched=False)
    with pytest.raises(InputError, match="margin"):
        footprint_cells(schema, margin=-0.1, touched=False)
    text = (load_schema("crowdnav").source and open(load_schema("crowdnav").source).read()) or ""
    start = text.index("[robot]")
    end = text.index("[grid]")
    f = tmp_path / "nogeo.toml"
    f.write_text(text[:start] + text[end:])
    with pytest.raises(InputError, match="no robot geometry"):
        footprint_cells(load_schema(f), touched=False)


def test_stop_sweeps_nothing_and_forward_sweeps_the_front():
    swept = {s.action: s for s in footprint_cells(load_schema("crowdnav"), touched=False)}
    assert swept["stop"].cells == frozenset()
    # Forward for one step (0.1 m): the rings out to 0.5 m in the sectors the
    # robot's 0.43 m width covers there (-48..+48 degrees), nothing on the sides.
    assert swept["forward"].cells == {(r, c) for r in (0, 1) for c in (3, 4, 5, 6)}
    # Turning on the spot sweeps beside the body (its sides swing out), not behind a
    # straight front, and mirrors left to right.
    left, right = swept["rotate-left"].cells, swept["rotate-right"].cells
    assert {(r, 9 - c) for r, c in left} == right


def test_every_forward_action_sweeps_collisions_front_cone():
    """`collision` is implied by the footprint specs: its cells (rows 0..1 of columns
    4..5) lie in every forward action's swept set (specs/README.md, "Decisions")."""
    schema = load_schema("crowdnav")
    front = {(r, c) for r in (0, 1) for c in (4, 5)}
    for a, s in zip(schema.actions, footprint_cells(schema, touched=False), strict=True):
        if "forward" in a.tags:
            assert front <= s.cells, a.name
