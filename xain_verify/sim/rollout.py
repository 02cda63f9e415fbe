"""The one rollout path: episodes of a batch policy over several envs in lockstep.

Training evaluation, VIPER extraction, pretraining and ``xain-verify eval``
all roll policies out through :func:`run_episodes` and summarise them with
:func:`~xain_verify.sim.metrics.summarize`; nothing here imports torch.

Stepping k envs side by side lets a policy (network or tree) act on a batch of
k observations per call, which is where most of the time goes on the fast
backend. Episode ``i`` is always reset with seed ``seed + i``, so the results do
not depend on how many envs run in parallel.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._limits import MAX_PARALLEL
from ..exceptions import InputError
from .metrics import Trajectory

__all__ = ["Trajectory", "episode_success", "run_episodes"]

#: The most envs :func:`run_episodes` steps side by side (each holds a world).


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
    labeller: Callable[[object], np.ndarray] | None = None,
) -> list[Trajectory]:
    """Run ``n_episodes`` episodes of ``policy`` and return them in seed order.

    Parameters
    ----------
    policy : callable or None
        Maps a float32 batch ``(k, n_features)`` to ``k`` integer actions;
        None: the ``labeller`` acts.
    make_env : callable
        Creates one gymnasium env.
    n_episodes, seed : int
        Episode ``i`` is reset with seed ``seed + i``.
    n_parallel : int
        Envs stepped in lockstep.
    labeller : callable, optional
        A privileged teacher's ``log_probs(env) -> (n_actions,)``, called on
        every env before each step (it reads the world, not the observation,
        e.g. :meth:`~xain_verify.sim.planner.Planner.log_probs`); the rows are
        kept as ``Trajectory.labels``. With ``policy=None`` the teacher drives:
        each action is the label's argmax.
    record : bool
        Keep every visited observation (``Trajectory.states``). Actions and
        rewards are always kept, and so are the robot's poses, the pedestrians
        and the episode's layout when the env reports them (CrowdNav's
        ``info["pose"]``).

    Returns
    -------
    list of Trajectory
    """
    for name, value, low, cap in (
        ("n_episodes", n_episodes, 0, None),
        ("n_parallel", n_parallel, 1, MAX_PARALLEL),
    ):
        if (
            isinstance(value, bool)
            or not isinstance(value, int)
            or value < low
            or (cap is not None and value > cap)
        ):
            bounds = f"at least {low}" if cap is None else f"in {low}..{cap}"
            raise InputError(f"{name} must be an integer {bounds}, got {value!r}")
    if policy is None and labeller is None:
        raise InputError("a rollout needs a policy or a labeller")
    n_parallel = max(1, min(n_parallel, n_episodes))
    envs = [make_env() for _ in range(n_parallel)]
    try:
        out: dict[int, Trajectory] = {}
        next_ep = 0
        slots: list[dict | None] = [None] * n_parallel

        def start(k: int) -> None:
            nonlocal next_ep
            if next_ep >= n_episodes:
                slots[k] = None
                return
            obs, info = envs[k].reset(seed=seed + next_ep)
            slots[k] = {
                "i": next_ep, "obs": obs, "S": [], "A": [], "R": [], "P": [], "N": [], "L": []
            }  # fmt: skip
            _trace(slots[k], info)
            next_ep += 1

        for k in range(n_parallel):
            start(k)
        while any(s is not None for s in slots):
            live = [k for k, s in enumerate(slots) if s is not None]
            if labeller is not None:
                for k in live:
                    slots[k]["L"].append(np.asarray(labeller(envs[k]), dtype=np.float64))
            if policy is None:
                actions = np.array([int(np.argmax(slots[k]["L"][-1])) for k in live])
            else:
                batch = np.stack([slots[k]["obs"] for k in live]).astype(np.float32)
                actions = np.asarray(policy(batch)).astype(np.int64).reshape(-1)
            for k, a in zip(live, actions, strict=True):
                s = slots[k]
                if record:
                    s["S"].append(s["obs"])
                obs, reward, terminated, truncated, info = envs[k].step(int(a))
                s["A"].append(a)
                s["R"].append(float(reward))
                s["obs"] = obs
                _trace(s, info)
                if terminated or truncated:
                    out[s["i"]] = _finish(envs[k], s, seed, info, terminated, truncated, record)
                    start(k)
        return [out[i] for i in range(n_episodes)]
    finally:
        for env in envs:
            env.close()


def _trace(slot: dict, info: dict) -> None:
    if "pose" in info:
        slot["P"].append(info["pose"])
        slot["N"].append(info["pedestrians"])


def _finish(env, s, seed, info, terminated, truncated, record) -> Trajectory:
    event, success = episode_success(info, terminated, truncated)
    base = getattr(env, "unwrapped", env)
    traced = bool(s["P"])
    scenario = getattr(base, "scenario", None)
    return Trajectory(
        actions=np.asarray(s["A"], dtype=np.int64),
        rewards=np.asarray(s["R"], dtype=np.float64),
        event=event,
        success=success,
        seed=seed + s["i"],
        states=np.asarray(s["S"], dtype=np.float32) if record else None,
        poses=np.array(s["P"]) if traced else None,
        pedestrians=np.array(s["N"]) if traced else None,
        goal=info.get("goal"),
        dt=float(getattr(base, "dt", 0.1)),
        goal_tolerance=float(getattr(base, "goal_tolerance", 0.3)),
        scenario=getattr(scenario, "name", ""),
        layout=getattr(base, "layout", None),
        labels=np.asarray(s["L"]) if s["L"] else None,
    )
