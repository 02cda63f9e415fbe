"""Deterministic episode rollouts of a batch policy over several envs in lockstep.

Stepping k envs side by side lets a policy (network or tree) act on a batch of
k observations per call, which is where most of the time goes on the fast
backend. Episode ``i`` is always reset with seed ``seed + i``, so the results do
not depend on how many envs run in parallel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Episode", "episode_success", "run_episodes", "summarize"]


@dataclass
class Episode:
    """One finished episode.

    Attributes
    ----------
    seed : int
        The seed it was reset with.
    ret : float
        Undiscounted return.
    length : int
        Steps taken.
    event : str
        ``info["event"]`` at the end (``goal``, ``collision``, ``timeout``), or
        ``truncated`` / ``terminated`` for envs that do not report one.
    success : bool
        Reached the goal (or, without an ``event``, survived to truncation).
    states, actions, rewards : ndarray or None
        Visited observations, the actions taken and the rewards received,
        when recorded.
    """

    seed: int
    ret: float
    length: int
    event: str
    success: bool
    states: np.ndarray | None = None
    actions: np.ndarray | None = None
    rewards: np.ndarray | None = None


def episode_success(info: dict, terminated: bool, truncated: bool) -> tuple[str, bool]:
    """The end event and whether it counts as success."""
    event = info.get("event")
    if event is None:
        # Single-task envs like CartPole: surviving to the time limit is success.
        return ("truncated", True) if truncated and not terminated else ("terminated", False)
    return str(event), event == "goal"


def run_episodes(
    policy: Callable[[np.ndarray], np.ndarray],
    make_env: Callable[[], object],
    *,
    n_episodes: int,
    seed: int,
    n_parallel: int = 8,
    record: bool = False,
) -> list[Episode]:
    """Run ``n_episodes`` episodes of ``policy`` and return them in seed order.

    Parameters
    ----------
    policy : callable
        Maps a float32 batch ``(k, n_features)`` to ``k`` integer actions.
    make_env : callable
        Creates one gymnasium env.
    n_episodes, seed : int
        Episode ``i`` is reset with seed ``seed + i``.
    n_parallel : int
        Envs stepped in lockstep.
    record : bool
        Keep every visited observation and action.
    """
    n_parallel = max(1, min(n_parallel, n_episodes))
    envs = [make_env() for _ in range(n_parallel)]
    try:
        out: dict[int, Episode] = {}
        next_ep = 0
        slots: list[dict | None] = [None] * n_parallel

        def start(k: int) -> None:
            nonlocal next_ep
            if next_ep >= n_episodes:
                slots[k] = None
                return
            obs, _ = envs[k].reset(seed=seed + next_ep)
            slots[k] = {"i": next_ep, "obs": obs, "ret": 0.0, "n": 0, "S": [], "A": [], "R": []}
            next_ep += 1

        for k in range(n_parallel):
            start(k)
        while any(s is not None for s in slots):
            live = [k for k, s in enumerate(slots) if s is not None]
            batch = np.stack([slots[k]["obs"] for k in live]).astype(np.float32)
            actions = np.asarray(policy(batch)).astype(np.int64).reshape(-1)
            for k, a in zip(live, actions, strict=True):
                s = slots[k]
                if record:
                    s["S"].append(s["obs"])
                    s["A"].append(a)
                obs, reward, terminated, truncated, info = envs[k].step(int(a))
                s["ret"] += float(reward)
                if record:
                    s["R"].append(float(reward))
                s["n"] += 1
                s["obs"] = obs
                if terminated or truncated:
                    event, success = episode_success(info, terminated, truncated)
                    out[s["i"]] = Episode(
                        seed=seed + s["i"],
                        ret=s["ret"],
                        length=s["n"],
                        event=event,
                        success=success,
                        states=np.asarray(s["S"], dtype=np.float32) if record else None,
                        actions=np.asarray(s["A"], dtype=np.int64) if record else None,
                        rewards=np.asarray(s["R"], dtype=np.float64) if record else None,
                    )
                    start(k)
        return [out[i] for i in range(n_episodes)]
    finally:
        for env in envs:
            env.close()


def summarize(episodes: list[Episode]) -> dict:
    """Mean return, success rate, mean length and event counts of some episodes."""
    events: dict[str, int] = {}
    for ep in episodes:
        events[ep.event] = events.get(ep.event, 0) + 1
    return {
        "episodes": len(episodes),
        "mean_return": float(np.mean([ep.ret for ep in episodes])) if episodes else 0.0,
        "success_rate": float(np.mean([ep.success for ep in episodes])) if episodes else 0.0,
        "mean_length": float(np.mean([ep.length for ep in episodes])) if episodes else 0.0,
        "events": dict(sorted(events.items())),
    }
