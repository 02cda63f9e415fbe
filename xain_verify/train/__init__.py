"""Training of the PPO expert (XAI-N stage 1) and its safe expert file.

``xain-verify train --env crowdnav -o expert.zip`` runs PPO (stable-baselines3)
over the curriculum stages of ``configs/crowdnav.toml``; see :func:`train`.
An optional ``[pretrain]`` table first imitates a teacher controller (DAgger
rounds, critic fitted to returns); the crowdnav config uses it because PPO
from scratch settled on "stop" within this machine's budget (see
``_pretrain.py`` and ``trees/crowdnav/README.md``).

Expert file format (``format = "xain-expert"``, version 1)
----------------------------------------------------------
A zip archive with

``expert.json``
    Plain JSON: the network architecture (``net_arch``, ``activation``,
    ``scale_observations``), observation shape and bounds, ``n_actions``, the
    env it was trained on (gymnasium id, kwargs such as the action set, the
    curriculum stages), the policy schema (name and hash), and the training
    provenance (resolved config, seed, timesteps, wall time, every evaluation).
``policy.pt``
    The policy's ``state_dict``, read with ``torch.load(..., weights_only=True)``.
``optimizer.pt``, ``trainer.json``
    Checkpoints only: optimizer state (weights only) and trainer state, for ``--resume``.

Why not stable-baselines3's own ``model.zip``: it stores cloudpickled objects,
and unpickling a file runs arbitrary code. Nothing in an expert file is
unpickled; :func:`load_expert` rebuilds the
``ActorCriticPolicy`` from the JSON description and loads the tensors into it.
A file that is not an expert file (including an SB3 ``model.zip``) is refused
with an :class:`~xain_verify.exceptions.InputError` naming it.
"""

from ._config import TrainConfig, available_configs, load_config
from ._expert import Expert, load_expert, save_expert
from ._policies import load_policy, policy_data
from ._ppo import checkpoint_files, make_env, stage_env_factory, train

__all__ = [
    "Expert",
    "TrainConfig",
    "available_configs",
    "checkpoint_files",
    "load_config",
    "load_expert",
    "load_policy",
    "make_env",
    "policy_data",
    "save_expert",
    "stage_env_factory",
    "train",
]
