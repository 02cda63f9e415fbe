"""The planner as a registered teacher: the PPO warm start and M-VIPER's labeller."""

import numpy as np
from gymnasium import spaces

from xain_verify.train._expert import policy_kwargs
from xain_verify.train._registry import TEACHERS, make_teacher


def _policy(n_obs, n_actions):
    import torch as th
    from stable_baselines3.common.policies import ActorCriticPolicy

    th.manual_seed(0)
    low = np.array([0.0, -np.pi, 0.0] + [-np.inf] * (n_obs - 3), dtype=np.float32)
    high = np.array([20.0, np.pi, 9.0] + [np.inf] * (n_obs - 3), dtype=np.float32)
    return ActorCriticPolicy(
        spaces.Box(low, high, dtype=np.float32),
        spaces.Discrete(n_actions),
        lr_schedule=lambda _: 0.0,
        **policy_kwargs(net_arch=[16, 16], activation="tanh", scale_observations=True),
    )


def test_planner_is_a_registered_privileged_teacher():
    assert "planner" in TEACHERS
    teacher = make_teacher("planner")
    assert teacher.privileged and not hasattr(teacher, "predict")


def test_pretraining_with_the_planner_labels_in_the_env():
    from xain_verify.train import stage_env_factory
    from xain_verify.train._pretrain import pretrain

    env = {"id": "xain/CrowdNav-v0", "kwargs": {"backend": "fast", "action_set": 6}}
    make = stage_env_factory(env, "stage2")
    policy = _policy(n_obs=213, n_actions=6)
    settings = {"teacher": "planner", "rounds": 2, "episodes": 3, "epochs": 2, "batch_size": 64}
    summary = pretrain(
        policy, factories=[make], settings=settings, gamma=0.99, seed=0, log=lambda line: None
    )
    first, second = summary["rounds"]
    assert summary["teacher"] == "planner"
    assert first["rollout_policy"] == "teacher" and second["rollout_policy"] == "student"
    assert first["rollouts"]["success_rate"] == 1.0  # the planner drove round 1
    assert second["dataset_size"] > first["dataset_size"]


def test_mviper_with_the_planner_as_labeller():
    from xain_verify.extract import extract
    from xain_verify.sim import CrowdNavEnv
    from xain_verify.sim.baseline import ReactiveController

    class Expert:  # round 1's rollouts only: the planner labels
        def __init__(self):
            self.base = ReactiveController(schema="crowdnav")

        def predict(self, obs):
            return self.base.predict(obs)

        def log_probs(self, obs):  # pragma: no cover - never called with a teacher
            raise AssertionError("the expert labelled a state")

    result = extract(
        Expert(),
        [lambda: CrowdNavEnv(scenario="stage2", action_set=6)],
        method="mviper",
        iterations=2,
        episodes=3,
        eval_episodes=2,
        max_samples=2_000,
        teacher=make_teacher("planner"),
    )
    assert result.parameters["teacher"] == "planner"
    assert result.iterations[0]["rollout_policy"] == "expert"
    assert all(0 <= r["eval_agreement"] <= 1 for r in result.iterations)
