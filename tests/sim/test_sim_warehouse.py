"""The Warehouse-v0 env: the blocking rule and metrics, the person, stages, backends."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from support import assert_backends_agree

import xain_verify.sim  # noqa: F401  (registers the envs)
from xain_verify import InputError, load_schema
from xain_verify.sim import WarehouseEnv
from xain_verify.sim._warehouse_metrics import (
    BLOCK_LOOKAHEAD,
    PERSON_RADIUS,
    blocking_steps,
    following_distances,
    in_path,
    warehouse_episode_metrics,
    warehouse_summary,
)
from xain_verify.sim._warehouse_world import Person, warehouse_map
from xain_verify.sim.metrics import Trajectory

SCHEMA = load_schema("warehouse")
GRID = SCHEMA.grid
STOP = SCHEMA.action_index("stop")
REACH = PERSON_RADIUS + BLOCK_LOOKAHEAD + 0.33  # 0.33: the robot's bounding radius (m)


def _traj(robot_xy, person_xyh, event="timeout"):
    """A trajectory of T steps from T + 1 robot positions and person poses."""
    robot = np.column_stack([np.asarray(robot_xy, float), np.zeros(len(robot_xy))])
    person = np.asarray(person_xyh, float)[:, None, :]
    t = len(robot) - 1
    return Trajectory(
        poses=robot,
        actions=np.full(t, STOP),
        rewards=np.zeros(t),
        event=event,
        goal=person[-1, 0, :2],
        pedestrians=person,
        extra={"stage": 3},
    )


# -- the blocking rule on hand-made positions -------------------------------------------------


@pytest.mark.parametrize(
    ("robot", "heading", "blocks"),
    [
        ((1.0, 0.0), 0.0, True),  # straight ahead, 1 m
        ((REACH - 1e-9, 0.0), 0.0, True),  # at the end of the strip
        ((REACH + 1e-6, 0.0), 0.0, False),  # just past it
        ((0.5, 0.58), 0.0, True),  # ahead, at the strip's side edge
        ((0.5, 0.6), 0.0, False),  # beside the strip
        ((-0.5, 0.0), 0.0, False),  # behind the person
        ((0.0, 1.0), 0.0, False),  # level with the person, to the side
        ((0.0, 1.0), math.pi / 2, True),  # the same spot when the person walks +y
        ((-1.0, 0.0), math.pi, True),  # ahead of a person walking -x
    ],
)
def test_in_path_rule(robot, heading, blocks):
    assert bool(in_path(robot, (0.0, 0.0), heading)) is blocks


def test_blocking_metric_on_hand_made_trajectories():
    # The person walks +x at 0.5 m/s, the robot stands 1 m ahead for 4 steps and then
    # steps 1.5 m aside; the person waits for those 4 steps, then walks on.
    person = [(0.0, 0.0, 0.0)] * 5 + [(0.05 * k, 0.0, 0.0) for k in range(1, 6)]
    robot = [(1.0, 0.0)] * 5 + [(1.0, 1.5)] * 5
    traj = _traj(robot, person)
    blocked = blocking_steps(traj)
    assert blocked.tolist() == [True] * 4 + [False] * 5
    m = warehouse_episode_metrics(traj)
    assert m["blocking_steps"] == 4 and m["blocking_pct"] == pytest.approx(100 * 4 / 9)
    # Following behind, in the band: no blocking, all steps in band.
    behind = _traj(
        [(-1.0 + 0.05 * k, 0.0) for k in range(10)], [(0.05 * k, 0, 0) for k in range(10)]
    )
    m = warehouse_episode_metrics(behind)
    assert m["blocking_pct"] == 0.0 and m["in_band_pct"] == 100.0
    assert m["follow_distance_m"] == pytest.approx(1.0)
    # The robot ahead of a person walking away from it (-x) does not block.
    away = _traj([(1.0, 0.0)] * 4, [(-0.05 * k, 0.0, math.pi) for k in range(4)])
    assert not blocking_steps(away).any()
    s = warehouse_summary([traj, behind, away])
    assert s["blocking_pct"] == pytest.approx((100 * 4 / 9) / 3)
    assert s["blocking_episodes_pct"] == pytest.approx(100 / 3) and s["blocking_steps"] == 4
    lo, hi = s["blocking_episodes_pct_ci"]
    assert lo < 100 / 3 < hi


def test_following_distance_is_after_each_step():
    traj = _traj([(0, 0), (3, 0), (0, 4)], [(0, 0, 0), (0, 0, 0), (0, 0, 0)])
    assert following_distances(traj).tolist() == [3.0, 4.0]
    assert warehouse_episode_metrics(traj)["in_band_pct"] == 0.0


# -- the person -----------------------------------------------------------------------------


def test_person_waits_while_the_robot_is_in_its_path_and_walks_otherwise():
    p = Person(route=[(0, 0), (10, 0)], start=(0, 0), target=1, speed=0.5)
    p.step((1.0, 0.0), 0.1)
    assert p.waiting and p.pos.tolist() == [0.0, 0.0]
    p.step((1.0, 1.5), 0.1)
    assert not p.waiting and p.pos == pytest.approx([0.05, 0.0])
    p.step((-0.5, 0.0), 0.1)  # behind: walks on
    assert p.pos == pytest.approx([0.1, 0.0])


def test_person_turns_at_waypoints_and_loops():
    p = Person(route=[(0, 0), (0.12, 0), (0.12, 1)], start=(0, 0), target=1, speed=1.0)
    for _ in range(2):
        p.step((50, 50), 0.1)
    assert p.pos.tolist() == [0.12, 0.0] and p.target == 2
    assert p.heading == pytest.approx(math.pi / 2)


def test_routes_keep_clear_of_walls_and_shelves():
    from xain_verify.sim._scene import point_clearance

    world = warehouse_map()
    for route in world.routes:
        for a, b in zip(route, np.roll(route, -1, axis=0), strict=True):
            pts = a + np.linspace(0, 1, 50)[:, None] * (b - a)
            assert point_clearance(pts, world.boxes, np.zeros((0, 3))).min() > 0.9


# -- the env --------------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["fast", "pybullet"])
@pytest.mark.parametrize("stage", [1, 2, 3])
def test_check_env(backend, stage):
    env = gymnasium.make("xain/Warehouse-v0", stage=stage, backend=backend, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    frame = env.unwrapped.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3
    env.close()


def test_spaces_follow_the_warehouse_schema():
    env = WarehouseEnv(stage="follow")
    assert env.schema.name == "warehouse" and env.stage == 3
    low, high = SCHEMA.observation_bounds()
    assert np.array_equal(env.observation_space.low, low)
    assert np.array_equal(env.observation_space.high, high)
    assert env.action_space.n == 6 and WarehouseEnv(action_set=10).action_space.n == 10
    for bad in (0, 4, "run"):
        with pytest.raises(InputError, match="stage"):
            WarehouseEnv(stage=bad)
    for bad in ({"max_steps": 0}, {"person_speed": (0.5, 1.5)}, {"follow_reward": float("nan")}):
        with pytest.raises(InputError):
            WarehouseEnv(**bad)
    with pytest.raises(InputError, match="no options"):
        env.reset(seed=0, options={"scene": {}})


def _episode(env, policy, seed):
    obs, info = env.reset(seed=seed)
    out = [(obs, info, 0.0)]
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(int(policy.predict(obs[None])[0]))
        out.append((obs, info, r))
        done = term or trunc
    return out


def _trajectory(steps, stage):
    return Trajectory(
        poses=np.array([i["pose"] for _, i, _ in steps]),
        actions=np.array([int(o[2]) for o, _, _ in steps[1:]]),
        rewards=np.array([r for *_, r in steps[1:]]),
        event=steps[-1][1]["event"],
        goal=steps[-1][1]["goal"],
        pedestrians=np.array([i["pedestrians"] for _, i, _ in steps]),
        extra={"stage": stage},
    )


def test_seeded_determinism_and_observation_head():
    env = WarehouseEnv(stage=3)
    a, b = (_episode(env, WarehouseEnv.baseline(), 4) for _ in range(2))
    assert len(a) == len(b)
    for (o1, i1, r1), (o2, i2, r2) in zip(a, b, strict=True):
        assert np.array_equal(o1, o2) and r1 == r2
        assert np.array_equal(i1["pedestrians"], i2["pedestrians"])
    obs, info = a[0][0], a[0][1]
    dx, dy = info["pedestrians"][0, :2] - info["pose"][:2]
    assert obs[0] == pytest.approx(math.hypot(dx, dy), rel=1e-6)
    bearing = math.atan2(dy, dx) - info["pose"][2]
    assert obs[1] == pytest.approx(math.atan2(math.sin(bearing), math.cos(bearing)), abs=1e-6)
    assert obs[2] == STOP
    f = [GRID.indices(k) for k in range(3)]
    assert np.array_equal(obs[f[0]], obs[f[1]]) and np.array_equal(obs[f[0]], obs[f[2]])


def test_env_waits_are_the_blocking_metric():
    """The env's person waits exactly at the steps the pure metric calls blocking."""
    env = WarehouseEnv(stage=3)
    seen = 0
    for seed in range(12):
        steps = _episode(env, WarehouseEnv.baseline(), seed)
        waits = np.array([i["person_waiting"] for _, i, _ in steps[1:]])
        assert np.array_equal(blocking_steps(_trajectory(steps, 3)), waits)
        seen += waits.sum()
    assert seen > 0  # the follow controller does block: the rule was exercised


def test_stages_end_as_documented():
    teacher = WarehouseEnv.baseline()
    ends = {}
    for stage in (1, 2, 3):
        env = WarehouseEnv(stage=stage)
        for seed in range(6):
            steps = _episode(env, teacher, seed)
            info = steps[-1][1]
            ends.setdefault(stage, []).append(info["event"])
            if info["event"] == "goal" and stage < 3:
                assert env.world.left_room(info["pose"])
            if stage == 2 and info["event"] == "goal":
                dx, dy = info["pedestrians"][0, :2] - info["pose"][:2]
                assert math.hypot(dx, dy) <= env.find_distance
            if stage == 3 and info["event"] == "goal":
                m = warehouse_episode_metrics(_trajectory(steps, 3))
                assert m["in_band_pct"] >= 50.0 and len(steps) - 1 == env.max_steps
    assert all("goal" in e for e in ends.values())


def test_losing_the_person_ends_the_episode_and_blocking_keeps_them():
    """Standing still: the person walks off (lost), unless the robot stands in their way,
    which keeps them waiting in the band for the whole episode (blocking, yet a "goal")."""
    env = WarehouseEnv(stage=3)
    ends = set()
    for seed in range(8):
        env.reset(seed=seed)
        waits = 0
        while True:
            _, r, term, trunc, info = env.step(STOP)
            waits += info["person_waiting"]
            if term or trunc:
                break
        if info["event"] == "lost":
            assert term and r <= -10.0
        else:
            assert info["event"] == "goal" and trunc and waits > env.max_steps // 2
        ends.add(info["event"])
    assert ends == {"lost", "goal"}


def test_collision_with_a_wall(tmp_path):
    env = WarehouseEnv(stage=1)
    forward = SCHEMA.action_index("forward")
    events = []
    for seed in range(5):
        env.reset(seed=seed)
        term = trunc = False
        while not (term or trunc):
            _, r, term, trunc, info = env.step(forward)
        events.append((info["event"], r))
    assert any(e == "collision" and r <= -20 for e, r in events)


def test_trajectories_match_across_backends():
    """Same seed and actions: the same poses, person, events and grids on both backends."""
    actions = np.random.default_rng(3).choice([0, 2, 2, 2, 4, 3], size=160)
    assert_backends_agree(
        lambda backend: WarehouseEnv(stage=3, backend=backend),
        actions,
        seed=2,
        info_keys=("pose", "pedestrians"),
    )


# -- eval and Table III ---------------------------------------------------------------------


def test_world_picks_the_env_and_policies_must_speak_its_schema(tmp_path):
    from support import small_tree

    from xain_verify.sim import CrowdNavEnv, load_world
    from xain_verify.sim.evaluate import evaluate
    from xain_verify.train import load_policy

    assert load_world("warehouse-follow")[0] is WarehouseEnv
    assert load_world("stage1")[0] is CrowdNavEnv
    r = evaluate(WarehouseEnv.baseline(), scenario="warehouse-follow", episodes=3, seed=0)
    assert {"blocking_pct", "blocking_episodes_pct_ci", "in_band_pct"} <= set(r.summary)
    assert r.trajectories[0].scenario == "warehouse-follow"
    path = tmp_path / "crowd.json"
    small_tree(load_schema("crowdnav")).save(path)
    with pytest.raises(InputError, match="speaks schema 'crowdnav'"):
        load_policy(path, env=WarehouseEnv)
    with pytest.raises(InputError, match="speaks schema 'warehouse'"):
        evaluate(WarehouseEnv.baseline(), scenario="stage1", episodes=1)


def test_cli_eval_and_table_iii(tmp_path):
    import json

    from support import run_cli, small_tree

    tree = tmp_path / "w.json"
    small_tree(SCHEMA).save(tree)
    out = tmp_path / "plots"
    code, stdout, err = run_cli(
        "eval", "baseline", tree, "--scenario", "warehouse-follow", "--episodes", "2",
        "--json", tmp_path / "e.json", "--plot", out, "--wide",
    )  # fmt: skip
    assert code == 0, err
    assert (
        "% time <= 1.08 m in front" in stdout and "follow dist. (m)" in stdout
    )  # --wide: every column
    doc = json.loads((tmp_path / "e.json").read_text())
    episode = doc["results"][0]["episodes"][0]
    assert {"blocking_pct", "follow_distance_m", "in_band_pct"} <= set(episode)
    assert len(list(out.glob("*.png"))) == 2
    code, stdout, err = run_cli(
        "table", "--task", "warehouse", "--mviper", tree, "--episodes", "1", "-o", tmp_path / "t",
    )  # fmt: skip
    assert code == 0, err
    md = (tmp_path / "t" / "table.md").read_text()
    assert "# Table III" in md and "seeds 9500000..9500000" in md
    rows = {r["policy"]: r for r in json.loads((tmp_path / "t" / "table.json").read_text())["rows"]}
    row = rows["M-VIPER"]
    assert row["tree"]["nodes"] == 3 and row["tree"]["flagged_alg5"] == 1  # the stop leaf
    assert set(row["stages"]) == {"warehouse-leave", "warehouse-find", "warehouse-follow"}
    assert (tmp_path / "t" / "figures" / "warehouse-follow.png").stat().st_size > 0


@pytest.mark.slow  # a real training run: its quick profile trains for 1 minute of wall time
def test_quick_training_profile_learns_to_leave_the_room(tmp_path):
    """``xain-verify train --env warehouse --quick``: the CI smoke profile (stage 1 only)."""
    from support import run_cli

    from xain_verify.sim.rollout import run_episodes
    from xain_verify.train import load_expert

    expert_path = tmp_path / "expert.zip"
    code, _, err = run_cli(
        "train", "--env", "warehouse", "--quick", "--no-progress",
        "--checkpoint-dir", tmp_path / "ck", "-o", expert_path,
    )  # fmt: skip
    assert code == 0, err
    expert = load_expert(expert_path)
    assert expert.schema == "warehouse" and expert.env["stages"] == ["leave"]
    assert expert.env["id"] == "xain/Warehouse-v0"
    rng = np.random.default_rng(0)

    def success(policy):
        eps = run_episodes(policy, lambda: WarehouseEnv(stage=1), n_episodes=10, seed=77)
        return np.mean([t.success for t in eps])

    assert success(expert.predict) >= success(lambda o: rng.integers(0, 6, len(o))) + 0.3
