"""The world generator: reproducible, valid and reachable worlds; names; sources; bad input."""

import numpy as np
import pytest

from xain_verify import InputError
from xain_verify.cli import main
from xain_verify.sim import CrowdNavEnv, load_scenario
from xain_verify.sim import _generate as gen
from xain_verify.sim._grid import ROBOT_INFLATE, free_path, occupancy
from xain_verify.sim._scene import footprint_clearance, point_clearance

FAMILIES = sorted(gen.FAMILIES)


@pytest.mark.parametrize("family", FAMILIES)
def test_worlds_are_reproducible_valid_and_reachable(family):
    for seed in range(25):
        world = gen.generate_world(family, seed)
        again = load_scenario(f"gen/{family}/{seed}")
        assert world.name == again.name == f"gen/{family}/{seed}"
        assert world.boxes == again.boxes and world.cylinders == again.cylinders
        assert world.pedestrians == again.pedestrians and world.start == again.start
        assert not world.heldout and world.stage is None
        lay = world.sample(np.random.default_rng(seed))
        # Checked independently of the generator's 10 cm grid: a 5 cm grid.
        assert free_path(lay, world.arena, inflate=ROBOT_INFLATE, res=0.05), (family, seed)
        assert footprint_clearance(lay.start, lay.boxes, lay.circles).min() > 0
        assert point_clearance(lay.goal[None], lay.boxes, lay.circles)[0] > 0.2
        if len(lay.routes):
            first = np.array([r[0] for r in lay.routes])
            assert (np.hypot(*(first - lay.start[:2]).T) - lay.radii).min() > 0.4
        assert np.all(lay.speeds <= 1.0)


def test_families_differ_by_seed_and_fixed_parameters_hold():
    a, b = gen.generate_world("pillars", 1), gen.generate_world("pillars", 2)
    assert a.cylinders != b.cylinders
    thin = gen.generate_world("pillars", 1, radius=0.06, gap=0.8)
    assert thin.name == "gen/pillars/1/gap=0.8,radius=0.06"
    assert {c.radius for c in thin.cylinders} == {0.06}
    assert load_scenario("gen/pillars/1/radius=0.06,gap=0.8").cylinders == thin.cylinders
    # Every variant of the dead ends and both kinds of crowd can be asked for.
    for variant in range(3):
        w = gen.generate_world("deadend", 4, variant=variant)
        assert f"variant {variant}" in w.description
    corridor = gen.generate_world("crowd", 4, variant=1, oncoming=3, crossing=0)
    assert len(corridor.pedestrians) >= 1


def test_unreachable_worlds_are_never_produced(monkeypatch):
    """A builder whose first attempt walls the goal off: the world returned is a later attempt."""
    calls = []
    real = gen._BUILDERS["doorway"]

    def walled_first(world, values):
        data = real(world, values)
        calls.append(len(calls))
        if len(calls) == 1:
            w, h = data["arena"]["size"]
            sx, gx = data["start"]["x"], data["goal"]["x"]
            sy, gy = data["start"]["y"], data["goal"]["y"]
            # A closed box round the goal: the goal stays free, no path reaches it.
            data["obstacles"] = data["obstacles"] + [
                {"kind": "wall", "from": [gx - 0.6, gy - 0.6], "to": [gx + 0.6, gy - 0.6]},
                {"kind": "wall", "from": [gx + 0.6, gy - 0.6], "to": [gx + 0.6, gy + 0.6]},
                {"kind": "wall", "from": [gx + 0.6, gy + 0.6], "to": [gx - 0.6, gy + 0.6]},
                {"kind": "wall", "from": [gx - 0.6, gy + 0.6], "to": [gx - 0.6, gy - 0.6]},
            ]
            assert (sx, sy) != (gx, gy) and w > 0 and h > 0
        return data

    monkeypatch.setitem(gen._BUILDERS, "doorway", walled_first)
    world = gen.generate_world("doorway", 3)
    assert len(calls) >= 2
    lay = world.sample(np.random.default_rng(0))
    assert free_path(lay, world.arena)

    def always_walled(world, values):
        calls.clear()
        return walled_first(world, values)

    monkeypatch.setitem(gen._BUILDERS, "doorway", always_walled)
    with pytest.raises(InputError, match=r"no valid world in 20 attempts.*not reachable"):
        gen.generate_world("doorway", 3)


def test_the_grid_bound_is_conservative():
    """Every free cell's clearance is at most the exact distance to the nearest shape."""
    for family in FAMILIES:
        world = gen.generate_world(family, 7)
        lay = world.sample(np.random.default_rng(0))
        grid = occupancy(lay.boxes, lay.circles, world.arena, res=0.1)
        ny, nx = grid.clearance.shape
        rows, cols = np.mgrid[0:ny, 0:nx]
        pts = grid.origin + np.column_stack([cols.ravel(), rows.ravel()]) * grid.res
        exact = point_clearance(pts, lay.boxes, lay.circles)
        bound = grid.clearance.ravel()
        outside = exact > 0
        assert (bound[outside] <= exact[outside] + 1e-9).all()
        assert (exact[outside] - bound[outside]).max() <= 2 * grid.res


def test_a_source_draws_a_new_world_per_reset_and_keeps_seeding():
    env = CrowdNavEnv(scenario="gen/mix")
    env.reset(seed=11)
    first = env.layout
    env.reset()
    second = env.layout
    env.reset(seed=11)
    again = env.layout
    assert np.array_equal(first.boxes, again.boxes) and np.array_equal(first.start, again.start)
    assert not (
        first.boxes.shape == second.boxes.shape and np.array_equal(first.boxes, second.boxes)
    )
    assert env.scenario.name == "gen/mix" and not env.scenario.heldout
    env.close()
    src = load_scenario("gen/pillars/gap=0.9")
    assert isinstance(src, gen.WorldFamily) and src.params == {"gap": 0.9}
    seed = 5
    lay = src.sample(np.random.default_rng(seed))
    world = src.world(int(np.random.default_rng(seed).integers(0, 2**32 - 1, endpoint=True)))
    assert np.array_equal(lay.circles, world.sample(np.random.default_rng(0)).circles)


def test_the_vector_env_runs_a_source():
    from xain_verify.sim.vector import CrowdNavVectorEnv

    vec = CrowdNavVectorEnv(3, scenario="gen/corridor")
    obs, _ = vec.reset(seed=0)
    for _ in range(5):
        obs, *_ = vec.step(np.full(3, 2))
    assert obs.shape == (3, 213)
    vec.close()


@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("gen/forest/1", "unknown world family 'forest'"),
        ("gen/pillars/1/gap=0.1", "gen/pillars/1/gap=0.1:gap: 0.1 is out of range; use 0.5..3"),
        ("gen/pillars/1/size=2", "unknown parameter 'size'"),
        ("gen/pillars/1/gap=wide", "gap: expected a number"),
        ("gen/pillars/99999999999", "seed 99999999999 is out of range"),
        ("gen/pillars/-3", "expected a world seed"),
        ("gen/pillars/1.5", "expected a world seed"),
        ("gen/deadend/1/variant=1.5", "variant: expected an integer"),
        ("gen/pillars/1/gap=0.8/radius=0.1", "expected gen/FAMILY[/SEED][/KEY=VALUE,...]"),
        ("gen/pillars/1/gap", "expected KEY=VALUE"),
        ("gen/pillars/1/gap=nan", "expected a finite number"),
    ],
)
def test_bad_names_are_located_input_errors(name, words):
    with pytest.raises(InputError) as err:
        load_scenario(name)
    assert words in str(err.value) and str(err.value).startswith("gen/")


def test_keyword_errors_of_the_api():
    with pytest.raises(InputError, match="unknown world family"):
        gen.generate_world("forest", 1)
    with pytest.raises(InputError, match="out of range"):
        gen.generate_world("pillars", 2**32)
    with pytest.raises(InputError, match=r"radius: 0\.01 is out of range"):
        gen.generate_world("pillars", 1, radius=0.01)
    with pytest.raises(InputError, match="unknown parameter"):
        gen.WorldFamily("crowd", gap=1.0)


def test_cli_exit_2_one_line(capsys):
    code = main(["eval", "baseline", "--scenario", "gen/pillars/3/gap=9", "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "gen/pillars/3/gap=9:gap: 9 is out of range" in err
    code = main(["eval", "baseline", "--scenario", "gen/dunes", "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "unknown world family 'dunes'" in err


def test_cli_evaluates_a_generated_world(capsys):
    code = main(["eval", "baseline", "--scenario", "gen/deadend/2", "--episodes", "2"])
    out = capsys.readouterr().out
    assert code == 0 and "scenario gen/deadend/2, 2 episodes" in out


def test_readme_documents_every_family_and_parameter():
    from xain_verify.sim._scenario import SCENARIO_DIR

    text = (SCENARIO_DIR / "README.md").read_text()
    assert gen.parameter_table() in text
    for family in gen.FAMILIES:
        assert f"| `{family}` |" in text
