"""Side collisions and dithering as measured from episodes (xain_verify.sim.failures)."""

import numpy as np

from xain_verify.model import load_schema
from xain_verify.sim.failures import measure, side_collision
from xain_verify.sim.metrics import Trajectory


def _traj(event, cells):
    schema = load_schema("crowdnav")
    s = np.zeros((2, schema.n_features), np.float32)
    s[:, 0] = 3.0
    for r, c in cells:
        s[-1, schema.grid.index(0, r, c)] = 1
    return schema, Trajectory(actions=np.array([2, 0]), rewards=np.zeros(2), event=event, states=s)


def test_side_collision_is_a_crash_with_the_front_cone_clear():
    schema, t = _traj("collision", [(0, 7)])  # something beside, 24-48 deg left
    assert side_collision(t, schema)
    schema, t = _traj("collision", [(1, 4)])  # right ahead: the front cone saw it
    assert not side_collision(t, schema)
    schema, t = _traj("goal", [(0, 7)])
    assert not side_collision(t, schema)


def test_measure_reports_its_seeds_and_shares():
    from xain_verify.sim import CrowdNavEnv
    from xain_verify.train import load_policy

    r = measure(load_policy("baseline", env=CrowdNavEnv), "stage1", episodes=2, seed=5)
    assert r["seeds"] == [5, 6] and r["episodes"] == 2
    for key in ("success_pct", "crash_pct", "stuck_pct", "side_collision_pct", "dither_pct"):
        assert 0 <= r[key] <= 100
    assert r["side_collision_pct"] <= r["crash_pct"]
