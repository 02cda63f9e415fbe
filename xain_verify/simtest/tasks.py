"""simtest's executor tasks: drawn worlds run (``simtest.worlds``), witnesses replayed
(``simtest.replays``).

``simtest.worlds`` runs one batch of drawn worlds, sent as their scenario
files' text and read back with the TOML reader's cap, and returns for each
the ``{property: how it failed}`` of :func:`~xain_verify.simtest.run_world`'s
episode: plain JSON, so a journal holds it as it is.

``simtest.replays`` replays a batch of a check report's witnesses (``replay
--all``): the tree travels as its JSON, each witness as its float32 values,
and the report's spec files as their bytes, re-read and re-bound on the
worker exactly as :func:`~xain_verify.simtest.bound_specs` does.
"""

from __future__ import annotations

import tomllib

from .._limits import MAX_TOML_BYTES
from ..exceptions import InputError
from ..execute import task
from ._properties import failures, resolve_properties, run_world
from ._world import World

__all__ = [
    "REPLAYS_PER_BATCH",
    "WORLDS_PER_BATCH",
    "replay_witnesses",
    "spec_files",
]

#: Worlds of one batch: one episode each, so a few dozen amortise a task's cost.
WORLDS_PER_BATCH = 25


def world_from_text(text: str) -> World:
    """A drawn world from its scenario file's text (within the TOML reader's cap)."""
    if not isinstance(text, str) or len(text.encode()) > MAX_TOML_BYTES:
        raise InputError(
            f"a drawn world sent to a worker is not TOML text under {MAX_TOML_BYTES} bytes"
        )
    try:
        return World(tomllib.loads(text))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"a drawn world sent to a worker is not TOML ({exc})") from None


@task("simtest.worlds")
def worlds(shared, *, worlds, properties, backend="fast") -> list[dict]:
    """``[{property: reason}]``, one per world of the batch, in order."""
    props = resolve_properties(properties)
    policy = shared["policy"]
    return [
        failures(run_world(policy, world_from_text(t), backend=backend)[0], props) for t in worlds
    ]


#: Witnesses of one ``replay --all`` batch (each a scene built and a run of the tree).
REPLAYS_PER_BATCH = 4


def spec_files(treport) -> dict:
    """Per spec of a check report: the spec file it names, as data (None when it is gone),
    with the report's parameters and file hash, for :func:`replays` to re-bind it."""
    from .._io import read_input

    out = {}
    for r in treport.results:
        try:
            data = read_input(r.path, kind="spec", max_bytes=MAX_TOML_BYTES)
        except (InputError, OSError, TypeError):
            out[r.name] = None
            continue
        out[r.name] = {
            "file": str(r.path),
            "bytes": data,
            "params": dict(r.parameters),
            "file_hash": r.file_hash,
        }
    return out


_CONDITIONS: dict = {}


def _bound_specs(specs: dict, schema) -> dict:
    """Per spec: the spec bound to the schema (re-read as :func:`~xain_verify.simtest.bound_specs`
    does: None when the file changed since the report), once per worker and run."""
    from ..execute import materialize, relocated
    from ..verify import load_spec

    key = (id(specs), schema.hash)
    if _CONDITIONS.get("key") != key:
        out = {}
        for name, d in specs.items():
            if d is None:
                out[name] = None
                continue
            try:
                spec = load_spec(materialize(d), params=d["params"])
            except InputError as exc:
                raise relocated(exc, d) from None
            out[name] = spec.bind(schema) if spec.file_hash == d["file_hash"] else None
        _CONDITIONS.update(key=key, value=out)
    return _CONDITIONS["value"]


@task("simtest.replays")
def replays(shared, *, witnesses, steps, backend, exact) -> list[dict]:
    """:func:`replay_summary` of each ``[spec, leaf, action, witness]`` of the batch."""
    import numpy as np

    from ._replay import replay
    from ._witnesses import replay_summary

    tree = shared["tree"]
    bound = _bound_specs(shared["specs"], tree.schema)  # judges every run, --exact too
    out = []
    for name, leaf, action, values in witnesses:
        witness = np.asarray(values, dtype=np.float32)
        if witness.shape != (tree.schema.n_features,):
            raise InputError(f"a witness of {name} has {witness.size} features, not the schema's")
        result = replay(
            tree,
            witness,
            action,
            steps=steps,
            backend=backend,
            leaf=leaf,
            condition=None if exact or bound.get(name) is None else bound[name].condition,
            spec=bound.get(name),
        )
        out.append(replay_summary(result))
    return out


def replay_witnesses(
    tree, treport, found, *, steps: int = 50, backend: str = "pybullet", exact=False, executor=None
) -> list[dict]:
    """``replay --all``: :func:`replay_summary` of every
    witness of ``found`` (from :func:`~xain_verify.simtest.report_witnesses`), in order, as batches over
    ``executor`` (default: this process); the summaries do not depend on it."""
    from ..execute import Batch, Executor
    from ..sim.tasks import policy_data

    items = [
        [name, int(v.leaf), v.action, v.witness.astype("float32").tolist()] for name, _, v in found
    ]
    batches = [
        Batch(
            {
                "witnesses": items[i : i + REPLAYS_PER_BATCH],
                "steps": steps,
                "backend": backend,
                "exact": bool(exact),
            },
            episodes=len(items[i : i + REPLAYS_PER_BATCH]),
        )
        for i in range(0, len(items), REPLAYS_PER_BATCH)
    ]
    own = executor is None
    executor = Executor() if own else executor
    try:
        done = executor.map(
            "simtest.replays",
            batches,
            shared={"tree": policy_data(tree), "specs": spec_files(treport)},
            desc="witnesses",
        )
    finally:
        if own:
            executor.close()
    return [s for batch in done for s in batch]
