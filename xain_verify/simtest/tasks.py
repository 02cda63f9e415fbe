"""The property search's executor task: drawn worlds run, their broken properties back.

``simtest.worlds`` runs one batch of drawn worlds, sent as their scenario
files' text and read back with the TOML reader's cap, and returns for each
the ``{property: how it failed}`` of :func:`~xain_verify.simtest.run_world`'s
episode: plain JSON, so a journal holds it as it is.
"""

from __future__ import annotations

import tomllib

from .._io import MAX_TOML_BYTES
from ..exceptions import InputError
from ..execute import task
from ._properties import failures, resolve_properties, run_world
from ._world import World

__all__ = ["WORLDS_PER_BATCH"]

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
