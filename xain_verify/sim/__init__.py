"""Simulated worlds: the crowd-navigation env, its scenarios and navigation metrics.

Importing this package registers ``xain/CrowdNav-v0`` with gymnasium::

    import gymnasium, xain_verify.sim
    env = gymnasium.make("xain/CrowdNav-v0", scenario="stage1", backend="fast")
    envs = gymnasium.make_vec("xain/CrowdNav-v0", num_envs=8, scenario="stage5",
                              vectorization_mode="vector_entry_point")  # batched, fast backend

Public modules: :mod:`.metrics` (Table-I metrics from trajectories, the one
summary), :mod:`.rollout` (the one rollout path), :mod:`.evaluate` (policies
in scenarios, the policy protocol) and :mod:`.oscillation` (the paper's
Algorithm 3: per-leaf states inside and outside oscillation).
"""

import gymnasium

from ._scenario import Layout, Scenario, available_scenarios, curriculum, load_scenario
from .baseline import ReactiveController
from .crowdnav import CrowdNavEnv

__all__ = [
    "CrowdNavEnv",
    "Layout",
    "ReactiveController",
    "Scenario",
    "available_scenarios",
    "curriculum",
    "load_scenario",
]

ENV_ID = "xain/CrowdNav-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="xain_verify.sim.crowdnav:CrowdNavEnv",
        vector_entry_point="xain_verify.sim.vector:CrowdNavVectorEnv",
    )
