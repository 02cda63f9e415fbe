"""Training speed: PPO env steps per second on the curriculum stages and on the generated worlds.

For every world (the five curriculum stages, then the generated sources
``gen/FAMILY``, a new world at every reset) this builds the training run's
own vector env and PPO model from a training configuration (default
``crowdnav_gen``: 8 envs with the training-only keyword arguments, the
config's network and PPO settings, one torch thread as ``train`` uses) and
times ``model.learn`` over ``--steps`` steps: rollouts (env stepping,
resets and world generation included) plus the gradient updates, i.e. what
a training run pays per step. All worlds are measured in the same run, so
read the ratio against ``stage5``; absolute figures depend on the load.
Usage::

    python benchmarks/train.py [--config crowdnav_gen] [--steps 8192] [--cpu-time]
"""

from __future__ import annotations

import argparse
import time

from xain_verify.sim._generate import FAMILIES
from xain_verify.train import load_config, stage_env_factory
from xain_verify.train._expert import policy_kwargs
from xain_verify.train._registry import import_env_module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="crowdnav_gen", help="shipped configuration name")
    parser.add_argument("--steps", type=int, default=8192, help="PPO steps per world")
    parser.add_argument("--seed", type=int, default=64000)
    parser.add_argument(
        "--cpu-time", action="store_true", help="process CPU time instead of wall clock"
    )
    args = parser.parse_args()
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    th.set_num_threads(1)
    clock = time.process_time if args.cpu_time else time.perf_counter
    config = load_config(args.config)
    import_env_module(config.env_id, config.env_import)
    env = {
        "id": config.env_id,
        "import": config.env_import,
        "kwargs": config.env_kwargs,
        "train_kwargs": config.train_kwargs,
        "stage_kwargs": config.stage_kwargs,
        "stage_key": config.stage_key,
    }
    worlds = [*[s for s in config.stages if not s.startswith("gen/")]]
    worlds += [f"gen/{f}" for f in FAMILIES]
    print(
        f"PPO steps/s ({config.name}: {config.n_envs} envs, n_steps {config.ppo['n_steps']}, "
        f"{args.steps} steps a world, {'CPU' if args.cpu_time else 'wall'} clock)"
    )
    print(f"{'world':<16}{'steps/s':>10}{'vs stage5':>11}")
    rates = {}
    for name in worlds:
        vec = DummyVecEnv([stage_env_factory(env, name, training=True)] * config.n_envs)
        vec.seed(args.seed)
        model = PPO(
            "MlpPolicy",
            vec,
            seed=0,
            device="cpu",
            verbose=0,
            policy_kwargs=policy_kwargs(
                net_arch=config.net_arch,
                activation=config.activation,
                scale_observations=config.scale_observations,
            ),
            **config.ppo,
        )
        start = clock()
        model.learn(args.steps)
        rates[name] = model.num_timesteps / (clock() - start)
        vec.close()
        ref = rates.get("stage5")
        ratio = f"{rates[name] / ref:>10.2f}x" if ref else f"{'':>11}"
        print(f"{name:<16}{rates[name]:>10.0f}{ratio}", flush=True)


if __name__ == "__main__":
    main()
