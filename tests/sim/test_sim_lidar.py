"""The lidar, the occupancy grid, and the equivalence of the two backends."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import assert_backends_agree

from xain_verify import load_schema
from xain_verify.sim import CrowdNavEnv
from xain_verify.sim._lidar import (
    BEAM_ANGLES,
    MAX_RANGE,
    FastWorld,
    GridFolder,
    PybulletWorld,
    cast_rays,
)
from xain_verify.sim._scene import footprint_clearance

SCHEMA = load_schema("crowdnav")
GRID = SCHEMA.grid
EDGES = np.array(GRID.row_edges_m)
# Grow or shrink every shape by 1 cm (half extents, radius).
BOX_CM = np.array([0, 0, 0.01, 0.01, 0])
CIRCLE_CM = np.array([0, 0, 0.01])


def test_beam_layout():
    deg = np.rad2deg(BEAM_ANGLES)
    assert len(deg) == 512
    assert deg[0] == pytest.approx(-120) and deg[-1] == pytest.approx(120)
    assert np.allclose(np.diff(deg), 240 / 511)
    folder = GridFolder(GRID)
    # Column 0 is the rightmost sector; 512 beams split 51 or 52 per 24-degree sector.
    assert folder.beam_col[0] == 0 and folder.beam_col[-1] == 9
    assert np.all(np.diff(folder.beam_col) >= 0)
    assert set(np.bincount(folder.beam_col)) <= {51, 52}


@pytest.mark.parametrize(
    "edges", [GRID.row_edges_m, (0.1, 0.5, 1.0), (0.2, 1.0, 5.0, 6.0), (0.0, 2.0, 3.5)]
)
def test_grid_folding_matches_its_definition(edges):
    """The folder's lookup table lights exactly the cells of the definition, edge values included."""
    grid = dataclasses.replace(GRID, rows=len(edges) - 1, row_edges_m=tuple(edges))
    folder = GridFolder(grid)
    rng = np.random.default_rng(0)
    special = np.array([*edges, 0.0, MAX_RANGE, *np.nextafter(edges, 0), 4.2])
    for _ in range(200):
        ranges = rng.uniform(0.0, 4.2, 512)
        pick = rng.random(512) < 0.4
        ranges[pick] = rng.choice(special, pick.sum())
        ranges = np.minimum(ranges, MAX_RANGE)
        row = np.searchsorted(np.asarray(edges), ranges, side="right") - 1
        lit = (row >= 0) & (row < grid.rows) & (ranges < MAX_RANGE)
        expected = np.zeros(grid.rows * grid.cols, np.float32)
        expected[row[lit] * grid.cols + folder.beam_col[lit]] = 1.0
        assert np.array_equal(folder(ranges), expected)


def test_wall_ahead_reads_exact_ranges():
    # A wall whose near face is the line x = 2, seen from the origin facing +x.
    boxes = np.array([[2.5, 0.0, 0.5, 20.0, 0.0]])
    ranges = cast_rays([0.0, 0.0, 0.0], boxes, np.zeros((0, 3)))
    expect = np.minimum(2.0 / np.cos(BEAM_ANGLES), MAX_RANGE)
    expect[np.cos(BEAM_ANGLES) <= 0] = MAX_RANGE
    assert np.allclose(ranges, expect, atol=1e-9)


def test_circle_behind_is_unseen_and_beam_inside_reads_zero():
    behind = np.array([[-1.0, 0.0, 0.3]])
    assert np.all(cast_rays([0, 0, 0], np.zeros((0, 5)), behind) == MAX_RANGE)
    around = np.array([[0.0, 0.0, 0.3]])
    assert np.all(cast_rays([0, 0, 0], np.zeros((0, 5)), around) == 0.0)


def _write_single_obstacle(tmp_path, rng_m, bearing_deg, radius):
    x, y = rng_m * np.cos(np.radians(bearing_deg)), rng_m * np.sin(np.radians(bearing_deg))
    path = tmp_path / "one.toml"
    path.write_text(
        f"""
[arena]
size = [12.0, 12.0]
walls = false
[start]
x = 0.0
y = 0.0
heading = 0
[goal]
x = -5.0
y = -5.0
[[obstacles]]
kind = "cylinder"
center = [{x}, {y}]
radius = {radius}
"""
    )
    return path


@pytest.mark.parametrize("backend", ["fast", "pybullet"])
@pytest.mark.parametrize(
    ("range_m", "bearing_deg", "radius", "cell"),
    [
        # (distance to centre, bearing + = left, radius) -> (row, col) worked out by hand
        (1.5, 30.0, 0.05, (4, 6)),  # 1.45-1.5 m in ring 1-2 m; 28-32 deg in sector 24..48
        (0.6, -60.0, 0.03, (2, 2)),  # 0.57-0.6 m in ring 0.5-0.7; sector -72..-48
        (2.5, 100.0, 0.1, (5, 9)),  # ring 2-3 m; sector 96..120, the leftmost
        (3.5, -5.0, 0.1, (6, 4)),  # ring 3-4 m; sector -24..0, just right of ahead
    ],
)
def test_one_obstacle_lights_exactly_its_cell(
    tmp_path, backend, range_m, bearing_deg, radius, cell
):
    env = CrowdNavEnv(
        scenario=_write_single_obstacle(tmp_path, range_m, bearing_deg, radius), backend=backend
    )
    try:
        obs, _ = env.reset(seed=0)
        stop = SCHEMA.action_index("stop")
        frames = [obs]
        for _ in range(3):
            frames.append(env.step(stop)[0])
        for obs in frames:
            for frame in range(3):
                lit = obs[GRID.indices(frame)]
                assert lit.sum() == 1, f"frame {frame}: {np.argwhere(lit)}"
                assert lit[cell] == 1
    finally:
        env.close()


def _random_scene(rng):
    nb, nc, npd = rng.integers(1, 7), rng.integers(0, 7), rng.integers(0, 5)
    boxes = np.column_stack(
        [
            rng.uniform(-4, 4, (nb, 2)),
            rng.uniform(0.05, 1.5, (nb, 2)),
            rng.uniform(-np.pi, np.pi, nb),
        ]
    )
    circles = np.column_stack([rng.uniform(-4, 4, (nc, 2)), rng.uniform(0.1, 0.6, nc)])
    radii = rng.uniform(0.2, 0.3, npd)
    peds = rng.uniform(-3, 3, (npd, 2))
    return boxes, circles, radii, peds


@pytest.fixture(scope="module")
def worlds():
    fast, ref = FastWorld(), PybulletWorld()
    yield fast, ref
    ref.close()


def test_backends_agree_on_random_scenes(worlds):
    """Same scan (1 cm) off grazing beams, same grids, same collision verdicts.

    A beam is *grazing* when growing and shrinking every shape by 1 cm moves
    its range by more than 5 cm (it skims a corner or a tangent). A grid cell
    may only differ because of a beam that grazes or ends within 1 cm of a
    ring edge; the test counts how often that happens.
    """
    fast, ref = worlds
    folder = GridFolder(GRID)
    rng = np.random.default_rng(2026)
    scans = exact_grids = collisions = grazed = 0
    for _ in range(25):
        boxes, circles, radii, peds = _random_scene(rng)
        fast.build(boxes, circles, radii)
        ref.build(boxes, circles, radii)
        shapes = np.vstack([circles, np.column_stack([peds, radii])])
        for _ in range(8):
            pose = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi)])
            r_fast, hit_fast = fast.sense(pose, peds)
            r_ref, hit_ref = ref.sense(pose, peds)
            gap = footprint_clearance(pose, boxes, shapes).min()
            if abs(gap) > 0.01:  # verdicts within 1 cm of contact are left to rounding
                assert hit_fast == hit_ref, (pose, gap)
                collisions += 1
            if gap < 0.01:
                continue  # a robot inside a shape has no meaningful scan
            scans += 1
            grow = cast_rays(pose, boxes + BOX_CM, shapes + CIRCLE_CM)
            shrink = cast_rays(pose, boxes - BOX_CM, shapes - CIRCLE_CM)
            grazing = np.abs(grow - shrink) > 0.05
            grazed += grazing.mean()
            assert np.abs(r_fast - r_ref)[~grazing].max() < 0.01
            g_fast, g_ref = folder(r_fast), folder(r_ref)
            exact_grids += np.array_equal(g_fast, g_ref)
            near_edge = np.min(np.abs(r_fast[:, None] - EDGES[None, :]), axis=1) < 0.01
            doubtful = grazing | near_edge
            patched = np.where(doubtful, r_fast, r_ref)
            assert np.array_equal(g_fast, folder(patched))
    assert scans > 100 and collisions > 150
    assert grazed / scans < 0.05  # the exclusion is a small minority of beams
    assert exact_grids >= 0.95 * scans


def test_env_trajectories_match_across_backends():
    """The same seed and actions give the same poses, events and scans in both envs."""
    actions = np.random.default_rng(5).choice([0, 2, 2, 2, 4], size=150)
    assert_backends_agree(
        lambda backend: CrowdNavEnv(scenario="stage4", backend=backend), actions, seed=11
    )


@pytest.mark.parametrize("world", [FastWorld, PybulletWorld])
def test_moving_pedestrian_collides_at_the_footprint(world):
    """A pedestrian (r = 0.25) ahead collides once closer than 0.255 + 0.25 m, in both backends."""
    w = world()
    w.build(np.zeros((0, 5)), np.zeros((0, 3)), np.array([0.25]))
    pose = np.array([0.0, 0.0, 0.0])
    verdicts = [w.sense(pose, np.array([[x, 0.0]]))[1] for x in (3.0, 0.52, 0.49, 3.0, 0.3)]
    assert verdicts == [False, False, True, False, True]
    w.close()


def _brute_force_scan(pose, boxes, circles):
    """Every beam against every shape, no culling: the reference for the span logic."""
    x, y, th = pose
    d = np.stack([np.cos(th + BEAM_ANGLES), np.sin(th + BEAM_ANGLES)], axis=1)
    out = np.full(512, MAX_RANGE)
    for cx, cy, r in circles:
        m = np.array([x - cx, y - cy])
        b, cc = d @ m, m @ m - r * r
        with np.errstate(invalid="ignore"):
            t = -b - np.sqrt(b * b - cc)
        t = np.where(b * b - cc >= 0, t, np.inf)
        t = 0.0 if cc < 0 else np.where(t >= 0, t, np.inf)
        out = np.minimum(out, t)
    for bx, by, hx, hy, yaw in boxes:
        c, s = np.cos(yaw), np.sin(yaw)
        ox, oy = c * (x - bx) + s * (y - by), -s * (x - bx) + c * (y - by)
        ux, uy = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-hx - ox) / ux, (hx - ox) / ux
            t3, t4 = (-hy - oy) / uy, (hy - oy) / uy
            tmin = np.fmax(np.fmin(t1, t2), np.fmin(t3, t4))
            tmax = np.fmin(np.fmax(t1, t2), np.fmax(t3, t4))
        out = np.minimum(out, np.where((tmax >= tmin) & (tmax >= 0), np.maximum(tmin, 0), np.inf))
    return out


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    heading=st.sampled_from([-np.pi, -np.pi / 2, 0.0, 2.0, np.pi]) | st.floats(-np.pi, np.pi),
)
def test_span_culling_never_drops_a_hit(seed, heading):
    """Shapes all round the robot (behind it, straddling +-180 deg, enclosing it)."""
    rng = np.random.default_rng(seed)
    nb, nc = rng.integers(0, 6), rng.integers(0, 8)
    boxes = np.column_stack(
        [rng.uniform(-5, 5, (nb, 2)), rng.uniform(0.02, 4, (nb, 2)), rng.uniform(-4, 4, nb)]
    )
    circles = np.column_stack([rng.uniform(-5, 5, (nc, 2)), rng.uniform(0.05, 2, nc)])
    pose = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), heading])
    assert np.allclose(cast_rays(pose, boxes, circles), _brute_force_scan(pose, boxes, circles))
