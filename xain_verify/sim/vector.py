"""Several CrowdNav envs stepped together, with one batched lidar call per step."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..exceptions import InputError
from ._lidar import FastBatch
from ._pedestrians import CrowdBatch
from .crowdnav import CrowdNavEnv

__all__ = ["CrowdNavVectorEnv"]


class CrowdNavVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~xain_verify.sim.CrowdNavEnv` on the fast backend.

    Each sub-env moves its robot as usual; then the pedestrian model, the
    lidar and the collision rule run for all of them in one set of numpy
    calls, which divides the fixed cost of those calls by ``num_envs``. Every sub-env gives
    exactly what a lone ``CrowdNavEnv`` with the same seed and actions gives
    (``tests/sim/test_sim_env.py`` checks it).

    Parameters
    ----------
    num_envs : int
    scenario : str or path
        As for ``CrowdNavEnv``; all sub-envs share it.
    **env_kwargs
        Any other ``CrowdNavEnv`` argument except ``backend`` and ``render_mode``.

    Notes
    -----
    Autoreset is *same-step* (``metadata["autoreset_mode"]``): when a sub-env
    ends, its row of the returned observation is already the first observation
    of the next episode, and ``infos["final_obs"]`` / ``infos["final_info"]``
    (object arrays, masked by ``infos["_final_obs"]``) hold the last ones.
    ``infos`` also carries ``event``, ``pose``, ``goal`` and ``scan`` for every
    sub-env. ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``.
    """

    metadata: ClassVar[dict] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int, *, scenario="stage1", **env_kwargs) -> None:
        if num_envs < 1:
            raise InputError(f"num_envs must be at least 1, got {num_envs}")
        if "backend" in env_kwargs or "render_mode" in env_kwargs:
            raise InputError("the vector env always uses the fast backend and does not render")
        self.envs = [CrowdNavEnv(scenario=scenario, **env_kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._batch = FastBatch([env._world for env in self.envs])
        self._crowds = CrowdBatch()

    def reset(self, *, seed=None, options=None):
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InputError(f"expected {self.num_envs} seeds, got {len(seeds)}")
        results = [
            env.reset(seed=s, options=options) for env, s in zip(self.envs, seeds, strict=True)
        ]
        obs = np.stack([r[0] for r in results])
        return obs, self._infos([r[1] for r in results])

    def step(self, actions):
        actions = np.asarray(actions).reshape(self.num_envs)
        before = np.array([env._move_robot(a) for env, a in zip(self.envs, actions, strict=True)])
        self._crowds.step([env._crowd for env in self.envs], before, self.envs[0].dt)
        poses = np.array([env._pose for env in self.envs])
        ranges, hits = self._batch.sense(poses, [env._crowd.pos for env in self.envs])
        obs = np.empty((self.num_envs, *self.single_observation_space.shape), np.float32)
        rewards = np.empty(self.num_envs)
        terminated = np.zeros(self.num_envs, bool)
        truncated = np.zeros(self.num_envs, bool)
        infos, final = [], {}
        for i, env in enumerate(self.envs):
            obs[i], rewards[i], terminated[i], truncated[i], info = env._conclude(
                ranges[i], hits[i]
            )
            if terminated[i] or truncated[i]:
                final[i] = (obs[i].copy(), info)
                obs[i], info = env.reset()
            infos.append(info)
        out = self._infos(infos)
        if final:
            mask = np.zeros(self.num_envs, bool)
            final_obs = np.full(self.num_envs, None, object)
            final_info = np.full(self.num_envs, None, object)
            for i, (o, info) in final.items():
                mask[i], final_obs[i], final_info[i] = True, o, info
            out.update(
                final_obs=final_obs, _final_obs=mask, final_info=final_info, _final_info=mask
            )
        return obs, rewards, terminated, truncated, out

    def _infos(self, infos: list[dict]) -> dict:
        peds = np.empty(self.num_envs, object)
        peds[:] = [info["pedestrians"] for info in infos]
        return {
            "event": np.array([info["event"] for info in infos], object),
            "pose": np.stack([info["pose"] for info in infos]),
            "goal": np.stack([info["goal"] for info in infos]),
            "scan": np.stack([info["scan"] for info in infos]),
            "pedestrians": peds,
        }

    def close_extras(self, **kwargs) -> None:
        for env in self.envs:
            env.close()
