"""Scenario files: the shipped curriculum and held-out world, sampling, and bad input."""

import numpy as np
import pytest
from support import BASE_SCENARIO as BASE

from xain_verify import InputError
from xain_verify.cli import main
from xain_verify.sim import available_scenarios, curriculum, load_scenario
from xain_verify.sim._scene import footprint_clearance, point_clearance


def test_curriculum_is_ordered_and_excludes_heldout():
    stages = curriculum()
    assert stages == ["stage1", "stage2", "stage3", "stage4", "stage5"]
    assert "heldout_plus" in available_scenarios() and "heldout_plus" not in stages
    scen = [load_scenario(s) for s in stages]
    assert [s.stage for s in scen] == [1, 2, 3, 4, 5]
    # From an empty field to a dense crowd.
    first, last = scen[0], scen[-1]
    assert not first.random_obstacles and not first.pedestrians and not first.random_pedestrians
    assert sum(g.count for g in last.random_pedestrians) >= 8 and last.random_obstacles


def test_heldout_plus_is_the_papers_scenario_10():
    s = load_scenario("heldout_plus")
    assert s.heldout and s.stage is None
    layout = s.sample(np.random.default_rng(0))
    assert np.allclose(layout.goal, [-14, -3])
    assert np.allclose(layout.start[:2], [-14, -11], atol=0.3)
    assert abs(np.degrees(layout.start[2]) - 90) <= 10
    # The straight line from start to goal crosses the walls.
    line = np.linspace([-14, -11], [-14, -3], 100)
    assert (point_clearance(line, layout.boxes, layout.circles) < 0).any()
    # The gap round the left end of the horizontal arm is about 2.3 m wide.
    gap_line = np.linspace([-16.9, -6.35], [-14.6, -6.35], 50)[1:-1]
    assert (point_clearance(gap_line, layout.boxes, layout.circles) > 0).all()


@pytest.mark.parametrize("name", available_scenarios())
def test_sampled_layouts_are_valid_and_reproducible(name):
    s = load_scenario(name)
    for seed in range(5):
        a, b = s.sample(np.random.default_rng(seed)), s.sample(np.random.default_rng(seed))
        assert np.array_equal(a.start, b.start) and np.array_equal(a.circles, b.circles)
        assert footprint_clearance(a.start, a.boxes, a.circles).min() > 0
        assert point_clearance(a.goal[None], a.boxes, a.circles)[0] > 0.2
        assert np.all(a.speeds <= 1.0)
        x0, y0, x1, y1 = s.arena
        assert x0 <= a.goal[0] <= x1 and y0 <= a.goal[1] <= y1
        if s.stage is not None:
            lo, hi = {"stage1": (1, 3), "stage2": (2, 5)}.get(name, (0, 99))
            assert lo - 1e-9 <= np.hypot(*(a.goal - a.start[:2])) <= hi + 1e-9


@pytest.mark.parametrize(
    ("extra", "where", "words"),
    [
        ("\nxx = 3\n", "goal.xx", "unknown key"),  # lands in [goal]
        (
            "\n[[obstacles]]\nkind = 'cylinder'\ncenter = [1.0]\nradius = 0.2\n",
            "obstacles[0].center",
            "[x, y]",
        ),
        ("\n[[obstacles]]\nkind = 'blob'\n", "obstacles[0].kind", "box, cylinder, wall"),
        (
            "\n[[obstacles]]\nkind = 'cylinder'\ncenter = [0.2, 0.0]\nradius = 0.3\n",
            "start",
            "inside an obstacle",
        ),
        (
            "\n[[obstacles]]\nkind = 'box'\ncenter = [3.0, 0.0]\nsize = [1.0, 1.0]\n",
            "goal",
            "inside an obstacle",
        ),
        (
            "\n[[pedestrians]]\nroute = [[2.0, 2.0], [2.0, -2.0]]\nspeed = 1.5\n",
            "pedestrians[0].speed",
            "top speed",
        ),
        (
            "\n[[random_pedestrians]]\ncount = 2\nspeed = [0.5, 1.2]\n",
            "random_pedestrians[0].speed",
            "top speed",
        ),
        (
            "\n[[obstacles]]\nkind = 'cylinder'\ncenter = [2.0, 2.0]\nradius = -1\n",
            "obstacles[0].radius",
            "positive",
        ),
    ],
)
def test_bad_scenario_names_file_and_key(tmp_path, extra, where, words):
    path = tmp_path / "bad.toml"
    path.write_text(BASE + extra)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert err.value.path == str(path)
    assert err.value.where == where
    assert words in str(err.value)


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (BASE.replace("x = 3.0", "x = 30.0"), "goal.x"),
        (BASE.replace("[goal]\nx = 3.0\ny = 0.0", "[goal]\ndistance = [2, 1]"), "goal.distance"),
        (BASE.replace("[arena]\nsize = [10.0, 10.0]", ""), "arena"),
        ("heldout = true\nstage = 2\n" + BASE, "stage"),
        ("\nmax_steps = 0\n" + BASE, "max_steps"),
        ("\nmax_stepz = 300\n" + BASE, "max_stepz"),
        (BASE.replace("y = 0.0\n[goal]", "y = 'zero'\n[goal]"), "start.y"),
    ],
)
def test_more_bad_keys(tmp_path, text, where):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_scenario(path)
    assert err.value.where == where and "bad.toml" in str(err.value)


def test_not_toml_and_unknown_name(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[arena\nsize = 3")
    with pytest.raises(InputError, match="not valid TOML"):
        load_scenario(path)
    with pytest.raises(InputError, match=r"unknown scenario 'stage99'.*stage1"):
        load_scenario("stage99")


def test_cli_reports_a_bad_scenario_in_one_line(tmp_path, capsys):
    path = tmp_path / "fast_ped.toml"
    path.write_text(BASE + "\n[[pedestrians]]\nroute = [[2.0, 2.0]]\nspeed = 2.0\n")
    code = main(["eval", "baseline", "--scenario", str(path), "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "fast_ped.toml:pedestrians[0].speed" in err


def test_point_clearance_agrees_with_surface_offsets():
    from xain_verify.sim._scene import surface_offsets

    rng = np.random.default_rng(0)
    for _ in range(30):
        pts = rng.uniform(-5, 5, (40, 2))
        nb, nc = rng.integers(1, 5), rng.integers(1, 5)
        boxes = np.column_stack(
            [rng.uniform(-4, 4, (nb, 2)), rng.uniform(0.1, 2, (nb, 2)), rng.uniform(-3, 3, nb)]
        )
        circles = np.column_stack([rng.uniform(-4, 4, (nc, 2)), rng.uniform(0.1, 1, nc)])
        gap, normal = surface_offsets(pts, boxes, circles)
        assert np.allclose(point_clearance(pts, boxes, circles), gap.min(axis=1))
        # Stepping 1 cm along the normal moves 1 cm away from that shape.
        shapes = [(boxes[j : j + 1], circles[:0]) for j in range(nb)]
        shapes += [(boxes[:0], circles[j : j + 1]) for j in range(nc)]
        for j, (b, c) in enumerate(shapes):
            out = gap[:, j] > 0.05
            moved, _ = surface_offsets(pts[out] + 0.01 * normal[out, j], b, c)
            assert np.allclose(moved[:, 0], gap[out, j] + 0.01)
    # A point 1 m right of a unit box's face.
    assert point_clearance([[2.0, 0.0]], np.array([[0, 0, 1, 1, 0.0]]), np.zeros((0, 3)))[0] == 1.0


#: The held-out worlds as frozen in commit 4470daf ("sim: freeze the held-out suite ...").
#: They are never edited; a broken one is replaced by a new file.
FROZEN = {
    "heldout/aisles": "ed8393a09d0d66384216c76e6d0c1562362c96a46cdcdbfac81a311ed459e38d",
    "heldout/crowd": "f729d995df8be36eb2c90c942c3a58f2f7d0d6b1357184e9ef20b75c57639395",
    "heldout/doorway": "42229852617095acd20161c5c485ef65117a3c921d7c2cf27d8bc38dddcf4426",
    "heldout/utrap": "a6cd43db1b7d7b7815870fc6b14a39f5755a4983d0eee6bab2e56c213d1e5084",
    # The second suite, frozen in commit 2eccd10 before any generated-world training.
    "heldout2/funnel": "9545877d1ec3ae2c2e9504cd2a762eb51242fbf7ff563d11c301cd2ce000bab9",
    "heldout2/junction": "5db09721905076b7a9fd542187c72b1921681386df79453b506350b8875be8fd",
    "heldout2/posts": "74b982222d4459ad8d1176621dfd3357853e7acc39e7f5fbc8e2d97f2e73fec4",
    "heldout2/slalom": "2954f5357c785f5a4fd41f7f663b8b65e26185e6d5ce9c5d6e9aee9a832927be",
}


def _free_path(layout, arena, inflate) -> bool:
    """The library's conservative free-path check (xain_verify/sim/_grid.py) on a 5 cm grid."""
    from xain_verify.sim._grid import free_path

    return free_path(layout, arena, inflate=inflate, res=0.05)


@pytest.mark.parametrize("name", sorted(FROZEN))
def test_heldout_worlds_are_frozen_and_solvable(name):
    import hashlib

    from xain_verify.sim import CrowdNavEnv
    from xain_verify.sim._scenario import SCENARIO_DIR
    from xain_verify.sim._scene import ROBOT_WIDTH

    path = SCENARIO_DIR / f"{name}.toml"
    assert hashlib.sha256(path.read_bytes()).hexdigest() == FROZEN[name]
    env = CrowdNavEnv(scenario=name)
    assert env.scenario.heldout and env.scenario.name == name
    for seed in range(10_000, 10_010):
        _, info = env.reset(seed=seed)
        lay = env.layout
        assert _free_path(lay, env.scenario.arena, ROBOT_WIDTH / 2 + 0.03), seed
        peds = info["pedestrians"]
        if len(peds):
            assert (np.hypot(*(peds[:, :2] - lay.start[:2]).T) - lay.radii).min() > 0.4
    # The check can fail: no robot fits through aisles or a doorway 1.2 m wide
    # with 0.62 m of clearance on each side.
    if name in ("heldout/aisles", "heldout/doorway"):
        assert not _free_path(lay, env.scenario.arena, 0.62)
    env.close()


def test_suites_are_disjoint_and_named_in_the_cli():
    from xain_verify.cli._sim import SUITE_NAMES
    from xain_verify.sim._scenario import SUITES, suite

    assert tuple(SUITES) == SUITE_NAMES
    first = [s.name for s in suite("heldout")]
    second = [s.name for s in suite("heldout2")]
    assert first == [*(n for n in sorted(FROZEN) if n.startswith("heldout/")), "heldout_plus"]
    assert second == [n for n in sorted(FROZEN) if n.startswith("heldout2/")]
    # Every held-out world is in exactly one suite, and no suite world trains.
    held = {n for n in available_scenarios() if load_scenario(n).heldout}
    assert held == set(first) | set(second) and not set(first) & set(second)
    assert not held & set(curriculum())
