"""Simulated worlds: the crowd-navigation and warehouse envs, scenarios and metrics.

Importing this package registers ``xain/CrowdNav-v0`` and ``xain/Warehouse-v0``
with gymnasium::

    import gymnasium, xain_verify.sim
    env = gymnasium.make("xain/CrowdNav-v0", scenario="stage1", backend="fast")
    env = gymnasium.make("xain/Warehouse-v0", stage=3)  # follow the person
    envs = gymnasium.make_vec("xain/CrowdNav-v0", num_envs=8, scenario="stage5",
                              vectorization_mode="vector_entry_point")  # batched, fast backend

Public modules: :mod:`.metrics` (Table-I metrics from trajectories) and
:mod:`.evaluate` (rollouts and the policy protocol).
"""

import gymnasium

from ._scenario import Layout, Scenario, available_scenarios, curriculum, load_scenario
from .baseline import ReactiveController
from .crowdnav import CrowdNavEnv
from .warehouse import WarehouseEnv

__all__ = [
    "CrowdNavEnv",
    "Layout",
    "ReactiveController",
    "Scenario",
    "WarehouseEnv",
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

WAREHOUSE_ID = "xain/Warehouse-v0"

if WAREHOUSE_ID not in gymnasium.registry:
    gymnasium.register(id=WAREHOUSE_ID, entry_point="xain_verify.sim.warehouse:WarehouseEnv")
