"""Warm start: behaviour cloning of a teacher controller before PPO (optional).

PPO from a random initialisation did not learn the crowdnav curriculum within
this machine's budget: random driving hits the arena walls (-20) more often
than it finds the goal (+20), and the policy settles on "stop" (return 0).
The warm start imitates a teacher (the simulator's reactive controller, or
the privileged planner, which labels in the env as the rollouts go) with
DAgger rounds: round 1 rolls out the teacher; later rounds roll out the
student and the teacher relabels. The value network is fitted at the same
time to the discounted returns of those rollouts, so that PPO's first
advantages are meaningful. PPO then trains the whole network on the env's
reward over the curriculum; the expert is what PPO makes of the warm start.
"""

from __future__ import annotations

import numpy as np

from ..sim.metrics import summarize
from ..sim.rollout import run_episodes
from ._registry import make_teacher

__all__ = ["pretrain"]


def _discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    out = np.empty_like(rewards)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


def pretrain(
    policy, *, factories, settings: dict, gamma: float, seed: int, log, progress: bool = False
) -> dict:
    """Fit ``policy`` (an SB3 ActorCriticPolicy) to a teacher; return a JSON summary.

    Parameters
    ----------
    policy : ActorCriticPolicy
        Trained in place: actor by cross-entropy on the teacher's labels,
        critic by squared error on discounted returns.
    factories : list of callables
        Training env factories, one per curriculum stage; episodes are split over them.
    settings : dict
        ``[pretrain]`` of the config: ``teacher``, ``rounds``, ``episodes``,
        ``epochs``, ``batch_size``, ``learning_rate``, ``value_coef``.
    gamma : float
        Discount of the value targets (PPO's).
    log : callable
        Receives one line per round (printed through the bar with ``tqdm.write``).
    progress : bool
        Show a progress bar on stderr, one step per rollout and per fitting epoch.
    """
    import torch as th
    from tqdm import tqdm

    teacher = make_teacher(settings["teacher"])
    # A privileged teacher (the planner) labels in the env during the rollouts.
    labeller = teacher.log_probs if getattr(teacher, "privileged", False) else None
    rounds = int(settings.get("rounds", 3))
    n_eps = int(settings.get("episodes", 48))
    epochs = int(settings.get("epochs", 8))
    batch = int(settings.get("batch_size", 256))
    value_coef = float(settings.get("value_coef", 0.5))
    optimizer = th.optim.Adam(policy.parameters(), lr=float(settings.get("learning_rate", 1e-3)))
    rng = np.random.default_rng(seed)

    def student(obs):
        with th.no_grad():
            return policy.get_distribution(th.as_tensor(obs)).distribution.logits.argmax(-1).numpy()

    S_all, A_all, G_all, history = [], [], [], []
    bar = tqdm(total=rounds * (1 + epochs), unit="step", desc="pretrain", disable=not progress)
    try:
        for r in range(1, rounds + 1):
            if r == 1:
                actor = None if labeller else teacher.predict
            else:
                actor = student
            episodes = []
            for j, make in enumerate(factories):
                n = n_eps // len(factories) + (1 if j < n_eps % len(factories) else 0)
                if n:
                    episodes += run_episodes(
                        actor,
                        make,
                        n_episodes=n,
                        seed=seed * 7919 + 100_000 * r + 1000 * j,
                        record=True,
                        labeller=labeller,
                    )
            bar.update()
            episodes = [ep for ep in episodes if ep.length]
            S = np.concatenate([ep.states for ep in episodes])
            S_all.append(S)
            if labeller:
                labels = np.concatenate([ep.labels.argmax(axis=1) for ep in episodes])
            else:
                labels = teacher.predict(S)
            A_all.append(np.asarray(labels, dtype=np.int64))
            G_all.append(np.concatenate([_discounted(ep.rewards, gamma) for ep in episodes]))
            X = th.as_tensor(np.concatenate(S_all))
            y = th.as_tensor(np.concatenate(A_all))
            g = th.as_tensor(np.concatenate(G_all), dtype=th.float32)
            policy.set_training_mode(True)
            for _ in range(epochs):
                order = rng.permutation(len(y))
                for k in range(0, len(y), batch):
                    idx = th.as_tensor(order[k : k + batch])
                    values, log_prob, _ = policy.evaluate_actions(X[idx], y[idx])
                    loss = -log_prob.mean() + value_coef * th.mean((values.flatten() - g[idx]) ** 2)
                    optimizer.zero_grad()
                    loss.backward()
                    th.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
                    optimizer.step()
                bar.update()
            policy.set_training_mode(False)
            accuracy = float((th.as_tensor(student(X.numpy())) == y).float().mean())
            record = {
                "round": r,
                "rollout_policy": "teacher" if r == 1 else "student",
                "rollouts": summarize(episodes),
                "dataset_size": len(y),
                "train_accuracy": accuracy,
            }
            history.append(record)
            roll = record["rollouts"]
            log(
                f"pretrain round {r} ({record['rollout_policy']} rollouts): success "
                f"{roll['success_rate']:.2f} {roll['events']}, {len(y)} states, "
                f"accuracy {accuracy:.3f}"
            )
    finally:
        bar.close()
    return {"teacher": settings["teacher"], "rounds": history}
