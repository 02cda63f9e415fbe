"""The CrowdNav-v0 env: gymnasium API, determinism, observation, dynamics, rewards, episode ends."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import xain_verify.sim  # noqa: F401  (registers the env)
from xain_verify import InputError, load_schema
from xain_verify.sim import CrowdNavEnv

SCHEMA = load_schema("crowdnav")
GRID = SCHEMA.grid
FORWARD, STOP = SCHEMA.action_index("forward"), SCHEMA.action_index("stop")
ROT_LEFT = SCHEMA.action_index("rotate-left")
FWD_LEFT = SCHEMA.action_index("forward-left")


def _scenario(tmp_path, body, name="s.toml"):
    path = tmp_path / name
    path.write_text(body)
    return path


FIELD = """
max_steps = {steps}
[arena]
size = [80.0, 80.0]
walls = false
[start]
x = 0.0
y = 0.0
heading = {heading}
[goal]
x = {gx}
y = {gy}
"""


@pytest.mark.parametrize("backend", ["fast", "pybullet"])
def test_check_env(backend):
    env = gymnasium.make(
        "xain/CrowdNav-v0", scenario="stage4", backend=backend, render_mode="rgb_array"
    )
    check_env(env.unwrapped, skip_render_check=False)
    frame = env.unwrapped.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()


def test_spaces_follow_the_schema():
    env = gymnasium.make("xain/CrowdNav-v0", scenario="stage1", backend="fast")
    assert env.observation_space.shape == (213,)
    assert env.observation_space.dtype == np.float32
    assert np.array_equal(env.observation_space.low, SCHEMA.low.astype(np.float32))
    assert np.array_equal(env.observation_space.high, SCHEMA.high.astype(np.float32))
    assert env.action_space.n == 6
    assert CrowdNavEnv(scenario="stage1", action_set=10).action_space.n == 10
    with pytest.raises(InputError):
        CrowdNavEnv(scenario="stage1", action_set=7)
    with pytest.raises(InputError):
        CrowdNavEnv(scenario="stage1", backend="gazebo")


def _run(seed, backend="fast", n=120):
    env = CrowdNavEnv(scenario="stage5", backend=backend)
    rng = np.random.default_rng(99)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(int(rng.integers(6)))
        out.append((obs, info, r))
        if term or trunc:
            out.append(env.reset())
    env.close()
    return out


def test_seeded_determinism():
    a, b, c = _run(3), _run(3), _run(4)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x[0], y[0])
        for key in ("scan", "pose", "goal", "pedestrians"):
            assert np.array_equal(x[1][key], y[1][key])
        assert x[1].get("event") == y[1].get("event")
        assert x[2:] == y[2:]
    assert not np.array_equal(a[0][1]["pose"], c[0][1]["pose"])


def test_observation_head_and_history(tmp_path):
    # Goal 30 m away, 90 degrees to the left of the heading.
    env = CrowdNavEnv(scenario=_scenario(tmp_path, FIELD.format(steps=50, heading=0, gx=0, gy=30)))
    obs, info = env.reset(seed=0)
    assert obs[0] == 20.0  # clipped to the schema's 20 m
    assert obs[1] == pytest.approx(math.pi / 2)  # + is left
    assert obs[2] == STOP
    obs, *_ = env.step(ROT_LEFT)
    assert obs[2] == ROT_LEFT
    assert obs[1] == pytest.approx(math.pi / 2 - 0.1)
    assert set(info) >= {"scan", "pose", "goal", "pedestrians", "event"}
    assert info["scan"].shape == (512,) and np.all(info["scan"] == 4.0)


def test_grid_history_shifts_one_frame_per_step():
    env = CrowdNavEnv(scenario="stage5")
    obs, _ = env.reset(seed=8)
    f = [GRID.indices(k) for k in range(3)]
    assert np.array_equal(obs[f[0]], obs[f[1]]) and np.array_equal(obs[f[0]], obs[f[2]])
    prev = obs
    for _ in range(20):
        obs, _, term, trunc, _ = env.step(FORWARD)
        if term or trunc:
            break
        assert np.array_equal(obs[f[1]], prev[f[0]])
        assert np.array_equal(obs[f[2]], prev[f[1]])
        prev = obs


def test_unicycle_is_integrated_exactly(tmp_path):
    env = CrowdNavEnv(
        scenario=_scenario(tmp_path, FIELD.format(steps=100, heading=0, gx=15, gy=15))
    )
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, info = env.step(ROT_LEFT)
    assert np.allclose(info["pose"], [0, 0, 1.0])  # 10 x 0.1 s at 1 rad/s, on the spot
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, info = env.step(FWD_LEFT)
    # v = w = 1: an arc of radius 1 m about (0, 1), 1 rad long.
    assert np.allclose(info["pose"], [math.sin(1), 1 - math.cos(1), 1.0])


def test_progress_goal_and_timeout_rewards(tmp_path):
    env = CrowdNavEnv(
        scenario=_scenario(tmp_path, FIELD.format(steps=100, heading=0, gx=1.05, gy=0))
    )
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(FORWARD)
    assert r == pytest.approx(0.2 * 0.1) and not term and info["event"] is None
    for _ in range(10):
        _, r, term, trunc, info = env.step(FORWARD)
        if term:
            break
    assert info["event"] == "goal" and term and not trunc
    assert r == pytest.approx(0.2 * 0.1 + 20.0)
    assert info["pose"][0] == pytest.approx(0.8)  # the first pose within the 0.3 m tolerance

    env = CrowdNavEnv(
        scenario=_scenario(tmp_path, FIELD.format(steps=5, heading=0, gx=9, gy=0), "t.toml")
    )
    env.reset(seed=0)
    steps = [env.step(STOP) for _ in range(5)]
    assert [s[2:4] for s in steps] == [(False, False)] * 4 + [(False, True)]
    assert [s[4]["event"] for s in steps] == [None] * 4 + ["timeout"]
    assert [s[1] for s in steps] == [0.0] * 5


WALL_AHEAD = """
[arena]
size = [10.0, 10.0]
walls = false
[start]
x = 0.0
y = 0.0
heading = 0
[goal]
x = -3.0
y = 0.0
[[obstacles]]
kind = "box"
center = [1.5, 0.0]
size = [1.0, 4.0]
"""


@pytest.mark.parametrize("backend", ["fast", "pybullet"])
def test_collision_and_proximity(tmp_path, backend):
    env = CrowdNavEnv(scenario=_scenario(tmp_path, WALL_AHEAD), backend=backend)
    env.reset(seed=0)
    # The wall's face is at x = 1.0 and the footprint's front at x + 0.255.
    rewards = []
    for _ in range(20):
        _, r, term, _, info = env.step(FORWARD)
        rewards.append(r)
        if term:
            break
    assert info["event"] == "collision"
    assert info["pose"][0] + 0.255 > 1.0 > info["pose"][0] + 0.255 - 0.1
    assert r == pytest.approx(-20.0 - 0.2 * 0.1 + -0.1 * (1 - info["scan"].min() / 0.5))
    # Proximity penalty starts once the nearest range is under 0.5 m.
    near = [r for r in rewards[:-1] if r < -0.2 * 0.1 - 1e-9]
    assert near and all(-0.2 < r < 0 for r in near)
    env.close()


def test_oscillation_penalty(tmp_path):
    env = CrowdNavEnv(
        scenario=_scenario(tmp_path, FIELD.format(steps=100, heading=0, gx=15, gy=0)),
        oscillation_reward=-1.0,
        progress_reward=0.0,
    )
    env.reset(seed=0)
    rot_right = SCHEMA.action_index("rotate-right")
    rewards = [env.step(a)[1] for a in [ROT_LEFT, ROT_LEFT, STOP, rot_right, rot_right, STOP]]
    assert rewards == [0, 0, 0, 0, -1.0, 0]


def test_pedestrians_never_outrun_the_robot():
    env = CrowdNavEnv(scenario="stage5")
    _, info = env.reset(seed=1)
    prev = info["pedestrians"][:, :2]
    assert len(prev) == 10
    moved = 0.0
    for _ in range(150):
        _, _, term, trunc, info = env.step(STOP)
        now = info["pedestrians"][:, :2]
        step = np.hypot(*(now - prev).T)
        assert np.all(step <= 0.9 * 0.1 + 1e-9)  # stage5's fastest walker, 0.9 m/s
        moved += step.sum()
        prev = now
        if term or trunc:
            break
    assert moved > 10.0  # they do walk


def test_render_draws_the_robot():
    env = CrowdNavEnv(scenario="heldout_plus", render_mode="rgb_array")
    assert env.render() is None  # nothing before reset
    env.reset(seed=0)
    frame = env.render()
    blue = np.all(frame == [40, 90, 200], axis=-1)
    assert 20 < blue.sum() < 400
    assert "human" not in env.metadata["render_modes"]


def test_vector_env_matches_lone_envs():
    """Each sub-env of the batched vector env is bit-for-bit a lone env with its seed."""
    from xain_verify.sim.vector import CrowdNavVectorEnv

    n = 4
    actions = np.random.default_rng(0).choice(6, size=(150, n), p=[0.2, 0.1, 0.4, 0.05, 0.2, 0.05])
    vec = CrowdNavVectorEnv(n, scenario="stage5")
    obs, infos = vec.reset(seed=10)
    assert obs.shape == (n, 213) and vec.action_space.shape == (n,)
    lone = [CrowdNavEnv(scenario="stage5") for _ in range(n)]
    for i, env in enumerate(lone):
        assert np.array_equal(env.reset(seed=10 + i)[0], obs[i])
    ends = 0
    for a in actions:
        obs, rewards, term, trunc, infos = vec.step(a)
        for i, env in enumerate(lone):
            o, r, te, tr, info = env.step(a[i])
            assert (r, te, tr) == (rewards[i], term[i], trunc[i])
            if te or tr:
                ends += 1
                assert infos["_final_obs"][i] and np.array_equal(infos["final_obs"][i], o)
                assert infos["final_info"][i]["event"] == info["event"]
                o, info = env.reset()
            assert infos["event"][i] == info["event"]
            assert np.array_equal(obs[i], o)
            assert np.array_equal(infos["pedestrians"][i], info["pedestrians"])
    assert ends >= 3  # autoreset was exercised
    vec.close()


def test_make_vec_uses_the_batched_env():
    from xain_verify.sim.vector import CrowdNavVectorEnv

    envs = gymnasium.make_vec(
        "xain/CrowdNav-v0", num_envs=3, scenario="stage2", vectorization_mode="vector_entry_point"
    )
    assert isinstance(envs, CrowdNavVectorEnv)
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (3, 213) and infos["pose"].shape == (3, 3)
    assert np.array_equal(obs[1], CrowdNavEnv(scenario="stage2").reset(seed=1)[0])
    envs.close()


@pytest.mark.parametrize("backend", ["fast", "pybullet"])
def test_lidar_collision_rule_is_the_papers(tmp_path, backend):
    # The wall's face is 0.74 m ahead: the footprint (0.255 m ahead of the
    # centre) touches it at step 5, 0.24 m away, the paper's nearest-range
    # rule (under 0.22 m) fires one step later.
    body = WALL_AHEAD.replace("center = [1.5, 0.0]", "center = [1.24, 0.0]")
    steps = {}
    for rule in ("footprint", "lidar"):
        env = CrowdNavEnv(scenario=_scenario(tmp_path, body), backend=backend, collision=rule)
        env.reset(seed=0)
        k, term = 0, False
        while not term and k < 20:
            _, _, term, _, info = env.step(FORWARD)
            k += 1
        assert info["event"] == "collision"
        steps[rule] = (k, float(info["scan"].min()))
        env.close()
    assert steps["footprint"][0] == 5 and steps["lidar"][0] == 6
    assert steps["footprint"][1] >= 0.22 > steps["lidar"][1]


def test_collision_rule_is_checked():
    with pytest.raises(InputError, match="collision rule"):
        CrowdNavEnv(scenario="stage1", collision="bumper")


def test_start_and_goal_keep_clear_of_fixed_route_pedestrians(tmp_path):
    # The pedestrian's walk starts inside the start and goal ranges; before the
    # loader kept starts clear of it, some resets overlapped it and collided at step 1.
    body = """
[arena]
size = [6.0, 6.0]
[start]
x = [-1.0, 1.0]
y = [-1.0, 1.0]
heading = [-180, 180]
[goal]
x = [-1.0, 1.0]
y = [-1.0, 1.0]
[[pedestrians]]
route = [[0.0, 0.0], [2.5, 2.5]]
speed = 1.0
radius = 0.3
"""
    env = CrowdNavEnv(scenario=_scenario(tmp_path, body))
    from xain_verify.sim._scene import footprint_clearance

    for seed in range(60):
        _, info = env.reset(seed=seed)
        ped = np.array([[0.0, 0.0, 0.3]])
        assert footprint_clearance(info["pose"], np.zeros((0, 5)), ped).min() > 0.3
        assert np.hypot(*info["goal"]) > 0.3 + 0.2
        info = env.step(STOP)[-1]
        assert info["event"] != "collision", seed
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_steps": 0}, "max_steps must be an integer in 1..100000"),
        ({"max_steps": 10**9}, "max_steps must be an integer"),
        ({"max_steps": 2.5}, "max_steps must be an integer"),
        ({"goal_tolerance": float("nan")}, "goal_tolerance must be a positive finite number"),
        ({"goal_tolerance": -0.3}, "goal_tolerance must be a positive finite number"),
        ({"proximity_range": 0.0}, "proximity_range must be a positive"),
        ({"goal_reward": float("inf")}, "goal_reward must be a finite number"),
        ({"collision_reward": "x"}, "collision_reward must be a finite number"),
    ],
)
def test_env_numbers_are_checked(kwargs, message):
    with pytest.raises(InputError, match=message):
        CrowdNavEnv(scenario="stage1", **kwargs)


def test_rollout_counts_are_checked():
    from xain_verify.sim.rollout import run_episodes

    def policy(obs):
        return np.zeros(len(obs), int)

    for kwargs, message in (
        ({"n_episodes": -1}, "n_episodes must be an integer at least 0"),
        ({"n_episodes": 2, "n_parallel": 0}, "n_parallel must be an integer in 1..256"),
        ({"n_episodes": 2, "n_parallel": 10**6}, "n_parallel must be an integer in 1..256"),
    ):
        with pytest.raises(InputError, match=message):
            run_episodes(policy, CrowdNavEnv, seed=0, **kwargs)
    assert run_episodes(policy, CrowdNavEnv, n_episodes=0, seed=0) == []


def test_collision_plots_name_what_was_hit(tmp_path):
    from xain_verify.sim._render import collision_target, plot_trajectories
    from xain_verify.sim.evaluate import evaluate

    class Forward:
        def predict(self, obs):
            return np.full(len(obs), FORWARD)

    wall = evaluate(Forward(), scenario=_scenario(tmp_path, WALL_AHEAD), episodes=1)
    (traj,) = wall.trajectories
    assert traj.event == "collision"
    kind, shape = collision_target(traj, traj.layout)
    assert kind == "box" and shape[0] == pytest.approx(1.5)  # the wall ahead, not an arena wall
    walker = WALL_AHEAD.replace(
        '[[obstacles]]\nkind = "box"\ncenter = [1.5, 0.0]\nsize = [1.0, 4.0]\n',
        "[[pedestrians]]\nroute = [[2.0, 0.0], [-2.0, 0.0]]\nspeed = 0.5\nradius = 0.25\n",
    )
    (hit,) = evaluate(
        Forward(), scenario=_scenario(tmp_path, walker, "p.toml"), episodes=1
    ).trajectories
    assert hit.event == "collision"
    kind, shape = collision_target(hit, hit.layout)
    assert kind == "pedestrian" and shape[2] == 0.25
    out = tmp_path / "plot.png"
    plot_trajectories(
        out,
        scenario=CrowdNavEnv(scenario=tmp_path / "s.toml").scenario,
        layouts=[traj.layout, hit.layout],
        trajectories=[traj, hit],
        schema=SCHEMA,
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
