"""The simulator's executor tasks (``sim.*``): evaluation episodes of a policy in a world.

``sim.episodes`` runs one batch (a policy, a world, a seed range) through the
one rollout path and returns its trajectories; ``sim.world`` rebuilds a world
on a worker from what :func:`world_data` sent: a scenario file's bytes (read
by the scenario reader, its caps and checks) or the name of a world made by
code (a warehouse stage, a generated ``gen/FAMILY/SEED`` world), resolved by
the worker's own xain-verify, which the executor checks is the driver's.

Trajectories travel back as they are; in a journal they are JSON
(:func:`encode_trajectories`), which reads back to the same arrays bit for bit.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .._limits import MAX_TOML_BYTES
from ..exceptions import InputError
from ..execute import Batch, Executor, Load, file_data, loader, materialize, relocated, task
from ._scenario import Layout
from .metrics import Trajectory

__all__ = [
    "BATCH_EPISODES",
    "decode_trajectories",
    "encode_trajectories",
    "evaluate_all",
    "policy_data",
    "world_data",
]

#: Episodes of one executor batch (consecutive seeds): small enough that a
#: 20-episode run spreads over two workers, large enough that a batch's cost
#: in the executor (benchmarks/execute.py) is noise beside its episodes.
BATCH_EPISODES = 10


def policy_data(policy) -> Load:
    """A tree or a world's baseline as data for the executor (an expert: ``train``'s).

    A tree travels as its JSON (and its schema file, when the schema is not a
    shipped one), read back on the worker by :meth:`TreePolicy.load`, its caps
    and its content-hash check included; a baseline by its task's schema name.

    Raises
    ------
    TypeError
        For a policy of another kind (:func:`xain_verify.train.policy_data`
        sends experts).
    """
    import json

    from ..model import TreePolicy, available_schemas, registered_schema

    if isinstance(getattr(policy, "baseline_of", None), str):
        return Load("sim.policy", {"kind": "baseline", "schema": policy.baseline_of}, local=policy)
    if isinstance(policy, TreePolicy):
        text = json.dumps(policy.to_dict(), indent=1) + "\n"
        data = {"kind": "tree", "tree": {"file": "tree.json", "bytes": text.encode()}}
        schema = policy.schema
        if not (
            schema.name in available_schemas()
            and registered_schema(schema.name).hash == schema.hash
        ):
            data["schema"] = file_data(schema.source, kind="schema", max_bytes=MAX_TOML_BYTES)
        return Load("sim.policy", data, local=policy)
    raise TypeError(f"a {type(policy).__name__} cannot be sent to executor workers")


@loader("sim.policy")
def _policy_from_data(data):
    from ..model import TreePolicy
    from . import envs

    kind = data.get("kind") if isinstance(data, dict) else None
    if kind == "baseline":
        env = envs().get(data.get("schema"))
        if env is None:
            raise InputError(f"no task speaks schema {data.get('schema')!r}")
        return env.baseline()
    if kind == "tree":
        schema = data.get("schema")
        try:
            return TreePolicy.load(
                materialize(data["tree"]), schema=None if schema is None else materialize(schema)
            )
        except InputError as exc:
            raise relocated(exc, data["tree"]) from None
    raise InputError("a policy sent to a worker is malformed")


def world_data(world) -> Load:
    """A loaded world as data for the executor: a scenario file's bytes (with the name the
    driver knows it by), or the name of a world made by code (a warehouse stage, a
    generated ``gen/...`` world), which the worker's own xain-verify makes again."""
    from ._scenario import SCENARIO_SOURCES

    path = getattr(world, "path", None)
    made = str(world.name).startswith(tuple(SCENARIO_SOURCES))  # "gen/...": made by code
    data = {"name": str(world.name)}
    if path is not None and not made:
        data |= file_data(path, kind="scenario", max_bytes=MAX_TOML_BYTES)
    return Load("sim.world", data, local=world)


@loader("sim.world")
def _load_world(data):
    from . import load_world

    if not isinstance(data, dict) or not isinstance(data.get("name"), str):
        raise InputError("a world sent to a worker is malformed")
    if "bytes" not in data:
        return load_world(data["name"])[1]
    try:
        world = load_world(materialize(data))[1]
    except InputError as exc:
        raise relocated(exc, data) from None
    # Its name and path as the driver knew them ("heldout/utrap"), not the private copy's.
    return dataclasses.replace(world, name=data["name"], path=Path(str(data.get("file"))))


def _array(a):
    if a is None:
        return None
    a = np.asarray(a)
    return {"dtype": a.dtype.str, "shape": list(a.shape), "data": a.ravel().tolist()}


def _unarray(d):
    if d is None:
        return None
    dtype = np.dtype(d["dtype"])
    if dtype.kind not in "biuf":
        raise ValueError(f"unexpected dtype {d['dtype']!r}")
    return np.asarray(d["data"], dtype=dtype).reshape(d["shape"])


_ARRAYS = ("actions", "rewards", "poses", "goal", "pedestrians", "states", "labels")
_VALUES = ("event", "success", "dt", "goal_tolerance", "scenario", "seed")
_LAYOUT = ("start", "goal", "boxes", "circles", "speeds", "radii")


def encode_trajectories(trajectories) -> list:
    """Trajectories as JSON data (numbers as written: float32 and float64 exactly)."""
    out = []
    for t in trajectories:
        if t.extra:
            raise ValueError("a trajectory with extra data cannot be journaled")
        d = {k: _array(getattr(t, k)) for k in _ARRAYS} | {k: getattr(t, k) for k in _VALUES}
        lay = t.layout
        d["layout"] = (
            None
            if lay is None
            else {k: _array(getattr(lay, k)) for k in _LAYOUT}
            | {"routes": [_array(r) for r in lay.routes]}
        )
        out.append(d)
    return out


def decode_trajectories(data) -> list:
    """What :func:`encode_trajectories` wrote, as trajectories again."""
    out = []
    for d in data:
        lay = d["layout"]
        layout = (
            None
            if lay is None
            else Layout(
                **{k: _unarray(lay[k]) for k in _LAYOUT},
                routes=[_unarray(r) for r in lay["routes"]],
            )
        )
        t = Trajectory(
            **{k: _unarray(d[k]) for k in _ARRAYS},
            **{k: d[k] for k in _VALUES},
            layout=layout,
        )
        out.append(t)
    return out


@task("sim.episodes", encode=encode_trajectories, decode=decode_trajectories)
def episodes(shared, *, policy, world, seed, episodes, backend="fast", record=False, env=None):
    """``episodes`` episodes of ``shared[policy]`` in ``shared[world]``, seeds ``seed`` up
    (``record``: with their states; ``env``: the env's keyword arguments)."""
    from .evaluate import rollouts

    return rollouts(
        shared[policy],
        scenario=shared[world],
        episodes=episodes,
        seed=seed,
        backend=backend,
        record=bool(record),
        **(env or {}),
    )


def evaluate_all(
    policies: dict,
    worlds,
    *,
    episodes: int,
    seed: int = 0,
    backend: str = "fast",
    collision: str = "footprint",
    executor=None,
    journal=None,
    resume: bool = False,
    record: bool = False,
    **env_kwargs,
) -> dict:
    """Every policy in every world on the same seeds, as batches over an executor.

    Parameters
    ----------
    policies : dict
        Label -> policy (a tree or a baseline), or its data
        (:class:`~xain_verify.execute.Load`, e.g. an expert's from
        :func:`xain_verify.train.policy_data`).
    worlds : list
        Loaded worlds (scenarios or warehouse stages).
    episodes, seed, backend, collision
        As for :func:`~xain_verify.sim.evaluate.evaluate`: episode ``k`` uses seed ``seed + k``.
    executor : Executor, optional
        Where the batches of :data:`BATCH_EPISODES` consecutive seeds run
        (default: this process). The results do not depend on it.
    journal, resume
        :meth:`~xain_verify.execute.Executor.map`'s.
    record : bool
        Keep every episode's states (``Trajectory.states``).
    **env_kwargs
        The env's other keyword arguments (plain values).

    Returns
    -------
    dict
        World name -> policy label -> :class:`~xain_verify.sim.evaluate.EvalResult`.
    """
    from .evaluate import eval_result

    shared = {
        f"policy:{label}": p if isinstance(p, Load) else policy_data(p)
        for label, p in policies.items()
    }
    shared |= {f"world:{w.name}": world_data(w) for w in worlds}
    plan = []
    for w in worlds:
        for label in policies:
            for k in range(0, episodes, BATCH_EPISODES):
                n = min(BATCH_EPISODES, episodes - k)
                args = {
                    "policy": f"policy:{label}",
                    "world": f"world:{w.name}",
                    "seed": seed + k,
                    "episodes": n,
                    "backend": backend,
                    "record": record,
                    "env": {"collision": collision, **env_kwargs},
                }
                plan.append((w.name, label, Batch(args, episodes=n)))
    own = executor is None
    executor = Executor() if own else executor
    try:
        done = executor.map(
            "sim.episodes", [b for *_, b in plan], shared=shared, journal=journal, resume=resume
        )
    finally:
        if own:
            executor.close()
    runs: dict = {}
    for (world, label, _), trajectories in zip(plan, done, strict=True):
        runs.setdefault(world, {}).setdefault(label, []).extend(trajectories)
    by_name = {w.name: w for w in worlds}
    return {
        world: {label: eval_result(t, by_name[world]) for label, t in by.items()}
        for world, by in runs.items()
    }
