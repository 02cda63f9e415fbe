"""Failure classes measured from episodes: side collisions, dithering.

A *side collision* is a collision at whose last decision the front cone the
shipped `collision` spec reads (grid columns 4-5, rows 0-1: within 0.5 m,
-24..+24 degrees) was clear: the robot hit something beside its heading,
typically while turning. ``dither`` is :func:`~xain_verify.sim.metrics.dither_steps`'
episode flag (three reversals of the turn in a row).

>>> from xain_verify.sim.failures import measure
>>> from xain_verify.train import load_policy
>>> policy = load_policy("trees/crowdnav/xain.json")         # doctest: +SKIP
>>> measure(policy, "stage5", episodes=20, seed=0)           # doctest: +SKIP
"""

from __future__ import annotations

from .evaluate import check_policy
from .metrics import dither_steps, turn_signs
from .rollout import run_episodes

__all__ = ["FRONT_CELLS", "measure", "side_collision"]

#: (rows, cols) of the shipped `collision` spec's front cone.
FRONT_CELLS = ((0, 1), (4, 5))


def side_collision(traj, schema) -> bool:
    """Whether the episode ended in a collision with the front cone clear at its last decision."""
    if traj.event != "collision" or traj.states is None or not len(traj.states):
        return False
    g = schema.grid
    last = traj.states[-1]
    rows, cols = FRONT_CELLS
    return not any(last[g.index(0, r, c)] for r in rows for c in cols)


def measure(policy, scenario, *, episodes: int, seed: int, backend: str = "fast") -> dict:
    """Success, crash, stuck, side-collision and dither shares (%) of ``episodes`` episodes.

    ``policy`` has ``predict(obs_batch) -> actions`` (a tree, an expert or the
    baseline, as :func:`xain_verify.train.load_policy` loads them); episode
    ``k`` uses seed ``seed + k``, as ``xain-verify eval`` does.
    """
    from ..model import load_schema
    from . import load_world
    from .metrics import summarize

    env, world = load_world(scenario)
    check_policy(policy, env)
    schema = load_schema(env.schema_name)

    def make_env():
        return env(**{env.world_key: world}, backend=backend, action_set=10)

    trajs = run_episodes(policy.predict, make_env, n_episodes=episodes, seed=seed, record=True)
    summary = summarize(trajs, schema)
    side = [side_collision(t, schema) for t in trajs]
    dither = [bool(dither_steps(turn_signs(t.actions, schema)).any()) for t in trajs]
    n = len(trajs)
    return {
        "episodes": n,
        "seeds": [seed, seed + n - 1],
        "success_pct": summary["success_pct"],
        "crash_pct": summary["crash_pct"],
        "stuck_pct": summary["stuck_pct"],
        "side_collision_pct": 100.0 * sum(side) / n,
        "side_share_of_crashes_pct": 100.0
        * sum(side)
        / max(1, sum(t.event == "collision" for t in trajs)),
        "dither_pct": 100.0 * sum(dither) / n,
    }
