"""Simulated worlds: the crowd-navigation and warehouse envs, scenarios and metrics.

Importing this package registers ``xain/CrowdNav-v0`` and ``xain/Warehouse-v0``
with gymnasium::

    import gymnasium, xain_verify.sim
    env = gymnasium.make("xain/CrowdNav-v0", scenario="stage1", backend="fast")
    env = gymnasium.make("xain/Warehouse-v0", stage=3)  # follow the person
    envs = gymnasium.make_vec("xain/CrowdNav-v0", num_envs=8, scenario="stage5",
                              vectorization_mode="vector_entry_point")  # batched, fast backend

Generated training worlds: any scenario name ``gen/FAMILY/SEED`` (one world)
or ``gen/FAMILY`` (a new world at every reset), or :func:`generate_world`
and :class:`WorldFamily` (see ``sim/scenarios/README.md``)::

    env = gymnasium.make("xain/CrowdNav-v0", scenario="gen/deadend")

Public modules: :mod:`.metrics` (Table-I metrics from trajectories, the one
summary), :mod:`.rollout` (the one rollout path), :mod:`.evaluate` (policies
in scenarios, the policy protocol), :mod:`.oscillation` (the paper's
Algorithm 3: per-leaf states inside and outside oscillation) and
:mod:`.planner` (the privileged planner, a teacher that reads the world).
"""

import gymnasium

from .._lazy import lazy_attributes
from ._generate import generate_world
from ._scenario import Layout, Scenario, available_scenarios, curriculum, load_scenario, suite
from .baseline import ReactiveController
from .crowdnav import CrowdNavEnv
from .warehouse import WarehouseEnv

# Plots load on first use: matplotlib is slow to import and most users never plot.
_LAZY = {"plot_comparison": "._render", "plot_trajectories": "._render"}


__getattr__ = lazy_attributes(__name__, _LAZY)


__all__ = [
    "CrowdNavEnv",
    "Layout",
    "ReactiveController",
    "Scenario",
    "WarehouseEnv",
    "available_scenarios",
    "curriculum",
    "envs",
    "generate_world",
    "load_scenario",
    "load_world",
    "plot_comparison",
    "plot_trajectories",
    "suite",
]

#: The tasks, by the schema they speak: a policy runs in the env of its schema.
#: Warehouse first: its world names are few and fixed, CrowdNav's are any scenario file.
_ENVS = (WarehouseEnv, CrowdNavEnv)


def envs() -> dict:
    """Schema name -> env class of every task."""
    return {env.schema_name: env for env in _ENVS}


def load_world(spec):
    """The env class and the world ``spec`` names, for ``eval`` and ``table``.

    A warehouse stage (``warehouse-leave``, ``warehouse-find``,
    ``warehouse-follow``, or a :class:`WarehouseStage`) or a CrowdNav scenario
    (shipped name, TOML path or :class:`Scenario`). Returns ``(env_class,
    world)``; ``env_class(**{env_class.world_key: world})`` builds the env.

    Raises
    ------
    InputError
        If ``spec`` names no world (the scenario loader's message).
    """
    for env in _ENVS:
        world = env.find_world(spec)
        if world is not None:
            return env, world
    raise AssertionError("CrowdNavEnv.find_world accepts or raises")  # pragma: no cover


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
