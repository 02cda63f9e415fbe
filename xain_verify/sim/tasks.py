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

import numpy as np

from .._io import MAX_TOML_BYTES
from ..exceptions import InputError
from ..execute import Load, file_data, loader, materialize, relocated, task
from ._scenario import Layout
from .metrics import Trajectory

__all__ = ["decode_trajectories", "encode_trajectories", "world_data"]


def world_data(world) -> Load:
    """A loaded world (scenario or warehouse stage) as data for the executor."""
    path = getattr(world, "path", None)
    if path is not None:
        data = file_data(path, kind="scenario", max_bytes=MAX_TOML_BYTES)
    else:
        data = {"name": str(world.name)}
    return Load("sim.world", data, local=world)


@loader("sim.world")
def _load_world(data):
    from . import load_world

    if not isinstance(data, dict):
        raise InputError("a world sent to a worker is malformed")
    if "name" in data:
        return load_world(str(data["name"]))[1]
    try:
        return load_world(materialize(data))[1]
    except InputError as exc:
        raise relocated(exc, data) from None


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
def episodes(shared, *, policy, world, seed, episodes, backend="fast", collision="footprint"):
    """``episodes`` episodes of ``shared[policy]`` in ``shared[world]``, seeds ``seed`` up."""
    from .evaluate import rollouts

    return rollouts(
        shared[policy],
        scenario=shared[world],
        episodes=episodes,
        seed=seed,
        backend=backend,
        collision=collision,
    )
