"""The checker's domain is exactly what the envs emit (specs/README.md, "The domain").

* a regression: a tree that stops when the goal is straight behind, with its
  threshold between float32(-pi) and the next float32 up, is flagged;
* every observation of random episodes, on every scenario and both backends,
  lies in the checker's domain, feature by feature;
* every extreme value of the domain is an observation the env can produce
  (or the env's docstring says why not).
"""

import json

import gymnasium
import numpy as np
import pytest
from sklearn.tree import DecisionTreeClassifier
from support import run_cli

import xain_verify.sim
from xain_verify import _float32, load_schema
from xain_verify.exceptions import InputError
from xain_verify.model import from_sklearn
from xain_verify.sim import CrowdNavEnv, available_scenarios
from xain_verify.sim._lidar import GridFolder, make_world
from xain_verify.verify import Report, check, domain_bounds

SCHEMA = load_schema("crowdnav")
GRID = SCHEMA.grid
LO, HI = domain_bounds(SCHEMA)
PI32 = float(np.float32(np.pi))
BEARING = SCHEMA.feature_index("goal_bearing")
STOP, FORWARD = SCHEMA.action_index("stop"), SCHEMA.action_index("forward")

OPEN_FIELD = """
max_steps = 20
[arena]
size = [80.0, 80.0]
walls = false
[start]
x = 0.0
y = 0.0
heading = 0.0
[goal]
x = {gx}
y = {gy}
"""


def first_observation(tmp_path, gx, gy, **kwargs):
    path = tmp_path / "s.toml"
    path.write_text(OPEN_FIELD.format(gx=gx, gy=gy))
    env = CrowdNavEnv(scenario=path, **kwargs)
    obs, _ = env.reset(seed=0)
    return env, obs


# ----------------------------------------------------------------------------- the regression


def bearing_tree():
    """scikit-learn's own fit: stop when the goal is straight behind, forward otherwise."""
    x = np.zeros((2, SCHEMA.n_features), np.float32)  # a still, empty scene
    x[:, 0] = 5.0
    x[:, 2] = STOP
    x[0, BEARING] = -PI32
    x[1, BEARING] = _float32.next_up(-PI32)
    clf = DecisionTreeClassifier(random_state=0).fit(x, [STOP, FORWARD])
    tree = from_sklearn(clf, schema=SCHEMA)
    # The threshold falls between the two float32 values: -3.1415926218...
    assert -PI32 < tree.threshold[0] < float(_float32.next_up(-PI32))
    assert tree.feature[0] == BEARING
    return tree


def test_the_env_emits_float32_minus_pi_when_the_goal_is_straight_behind(tmp_path):
    _, obs = first_observation(tmp_path, -1.0, 0.0)
    assert obs[BEARING] == np.float32(-np.pi) and float(obs[BEARING]) == LO[BEARING]
    tree = bearing_tree()
    assert tree.predict(obs[None])[0] == STOP  # the robot really freezes there


def test_stop_with_the_goal_behind_is_flagged(tmp_path):
    tree = bearing_tree()
    path = tmp_path / "behind.json"
    tree.save(path)
    code, out, err = run_cli("check", path, "--only-spec", "freezing", "--format", "json")
    assert code == 1, (out, err)
    (spec,) = Report.from_dict(json.loads(out)).trees[0].results
    (v,) = spec.violations
    w = v.witness
    assert w[BEARING] == np.float32(-np.pi)
    assert tree.predict(w[None])[0] == STOP
    # Same in the library and with every query sent to z3.
    for solver_only in (False, True):
        report = check([tree], ["freezing"], solver_only=solver_only)
        (result,) = report.trees[0].results
        assert [x.leaf for x in result.violations] == [v.leaf]


# ----------------------------------------------------------------------------- one definition


def registered_envs():
    """Ids of every gymnasium env that xain_verify registers."""
    ids = [
        env_id
        for env_id, spec in gymnasium.registry.items()
        if str(spec.entry_point).startswith("xain_verify.")
    ]
    assert xain_verify.sim.ENV_ID in ids
    return ids


@pytest.mark.parametrize("env_id", registered_envs())
def test_domain_is_every_registered_envs_observation_space(env_id):
    spaces = []
    for backend in ("fast", "pybullet"):
        for action_set in (6, 10):
            env = gymnasium.make(env_id, backend=backend, action_set=action_set)
            spaces.append((env.unwrapped.schema, env.observation_space))
            env.close()
    if gymnasium.registry[env_id].vector_entry_point:
        vec = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
        spaces.append((vec.envs[0].schema, vec.single_observation_space))
        vec.close()
    for schema, space in spaces:
        lo, hi = domain_bounds(schema)
        low, high = schema.observation_bounds()
        assert space.dtype == np.float32
        assert np.array_equal(space.low, low) and np.array_equal(space.high, high)
        assert np.array_equal(space.low.astype(np.float64), lo)
        assert np.array_equal(space.high.astype(np.float64), hi)


def test_real_bounds_are_the_casts_of_the_interval():
    for i, f in enumerate(SCHEMA.features):
        if f.kind == "real":
            assert LO[i] == float(np.float32(f.low)) and HI[i] == float(np.float32(f.high))
        else:
            assert (LO[i], HI[i]) == (f.low, f.high)
    # goal_bearing: float32(pi) > pi, so both ends lie outside [-pi, pi].
    assert LO[BEARING] == -PI32 < -np.pi and HI[BEARING] == PI32 > np.pi


# ----------------------------------------------------------------------------- the property


def assert_in_domain(obs, where):
    obs = np.asarray(obs)
    assert obs.dtype == np.float32, where
    x = obs.reshape(-1, SCHEMA.n_features).astype(np.float64)
    for j, f in enumerate(SCHEMA.features):
        col = x[:, j]
        bad = (col < LO[j]) | (col > HI[j]) | ~np.isfinite(col)
        if f.kind != "real":
            bad |= col != np.round(col)
        assert not bad.any(), f"{where}: {f.name} = {col[bad][0]!r} outside [{LO[j]}, {HI[j]}]"


def random_episodes(scenario, backend, steps, seed):
    """Observations of random-action episodes (10 actions, so prev_action spans 0..9)."""
    env = CrowdNavEnv(scenario=scenario, backend=backend, action_set=10)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out, a = [obs], 0
    for _ in range(steps):
        # Runs of one action reach far goals and turn full circles; random ones explore.
        if rng.random() < 0.3:
            a = int(rng.integers(10))
        obs, _, terminated, truncated, _ = env.step(a)
        out.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs)
    env.close()
    return np.stack(out)


def check_scenarios(steps_fast, steps_pybullet, seed=0):
    for scenario in available_scenarios():  # the curriculum and the held-out worlds
        for backend, steps in (("fast", steps_fast), ("pybullet", steps_pybullet)):
            obs = random_episodes(scenario, backend, steps, seed)
            assert_in_domain(obs, f"{scenario}/{backend}")
    vec = gymnasium.make_vec(
        xain_verify.sim.ENV_ID,
        num_envs=4,
        scenario="stage5",
        action_set=10,
        vectorization_mode="vector_entry_point",
    )
    obs, _ = vec.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps_fast // 4):
        assert_in_domain(obs, "vector/stage5")
        obs, *_ = vec.step(rng.integers(10, size=4))
    vec.close()


def test_random_episodes_stay_in_the_domain():
    check_scenarios(steps_fast=400, steps_pybullet=100)


@pytest.mark.slow
def test_random_episodes_stay_in_the_domain_long():
    check_scenarios(steps_fast=10_000, steps_pybullet=2_000, seed=1)  # about 5 minutes


# ----------------------------------------------------------------------------- the extremes


def test_goal_dist_extremes_are_observations(tmp_path):
    j = SCHEMA.feature_index("goal_dist")
    # The low end is not: no episode starts within the goal tolerance (the specs'
    # assume goal_dist > 0.3), but the smallest distance above it is observed.
    with pytest.raises(InputError, match=r"within 0\.3 m of the start"):
        first_observation(tmp_path, 0.0, 0.0)
    _, obs = first_observation(tmp_path, 0.0, 0.3 + 1e-12)
    assert obs[j] == np.float32(0.3) and float(obs[j]) > 0.3
    env, obs = first_observation(tmp_path, 0.0, 30.0)  # beyond the clip
    assert obs[j] == HI[j] == 20.0
    obs, *_ = env.step(FORWARD)
    assert obs[j] == HI[j]


@pytest.mark.parametrize(
    "gy, heading_deg, expected",
    [(0.0, 0.0, -PI32), (-1e-9, 0.0, -PI32), (1e-9, 0.0, PI32), (0.0, 1e-7, PI32)],
)
def test_goal_bearing_extremes_are_observations(tmp_path, gy, heading_deg, expected):
    path = tmp_path / "s.toml"
    path.write_text(
        OPEN_FIELD.format(gx=-1.0, gy=gy).replace("heading = 0.0", f"heading = {heading_deg}")
    )
    obs, _ = CrowdNavEnv(scenario=path).reset(seed=0)
    assert obs[BEARING] == np.float32(expected)
    assert float(obs[BEARING]) in (LO[BEARING], HI[BEARING])


def test_prev_action_extremes_are_observations(tmp_path):
    j = SCHEMA.feature_index("prev_action")
    env, obs = first_observation(tmp_path, 0.0, 30.0, action_set=10)
    assert obs[j] == STOP  # the documented start value
    assert env.step(0)[0][j] == LO[j] == 0
    assert env.step(9)[0][j] == HI[j] == 9
    # With the default 6 actions prev_action stays <= 5 (documented in CrowdNavEnv).
    env6 = CrowdNavEnv(scenario="stage1")
    env6.reset(seed=0)
    assert env6.step(5)[0][j] == 5
    with pytest.raises(Exception, match="outside Discrete"):
        env6.step(9)


def cell_centre(row, col):
    r = (GRID.row_edges_m[row] + GRID.row_edges_m[row + 1]) / 2
    a = np.deg2rad((GRID.col_edges_deg[col] + GRID.col_edges_deg[col + 1]) / 2)
    return r * np.cos(a), r * np.sin(a)


@pytest.mark.parametrize("backend", ["fast", "pybullet"])
def test_every_occupancy_bit_reads_0_and_1(backend):
    """0 in an open field; 1 with a thin post at the cell's centre, sensed by the backend."""
    world = make_world(backend)
    fold = GridFolder(GRID)
    pose = np.zeros(3)
    none = np.zeros((0, 2))
    world.build(np.zeros((0, 5)), np.zeros((0, 3)), np.zeros(0))
    assert not fold(world.sense(pose, none)[0]).any()
    for row in range(GRID.rows):
        for col in range(GRID.cols):
            x, y = cell_centre(row, col)
            world.build(np.zeros((0, 5)), np.array([[x, y, 0.03]]), np.zeros(0))
            frame = fold(world.sense(pose, none)[0])
            assert frame[row * GRID.cols + col] == 1.0, (backend, row, col)
    world.close()


def test_occupancy_bits_of_every_frame_are_observations(tmp_path):
    """Through the env: a post in one cell lights it in t, t-1 and t-2 (reset repeats t)."""
    row, col = 3, 7
    x, y = cell_centre(row, col)
    path = tmp_path / "post.toml"
    path.write_text(
        OPEN_FIELD.format(gx=0.0, gy=30.0)
        + f'[[obstacles]]\nkind = "cylinder"\ncenter = [{x}, {y}]\nradius = 0.03\n'
    )
    for backend in ("fast", "pybullet"):
        env = CrowdNavEnv(scenario=path, backend=backend)
        obs, _ = env.reset(seed=0)
        for frame in range(len(GRID.frames)):
            assert obs[GRID.index(frame, row, col)] == 1.0, (backend, frame)
        env.close()
