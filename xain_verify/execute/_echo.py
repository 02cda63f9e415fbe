"""``execute.echo``: the executor's own task, to measure it and to check a cluster.

It returns its argument (after sleeping ``sleep`` seconds) with the shared
value ``salt``, or refuses with ``fail`` as an input error. The per-batch
overhead benchmark (benchmarks/execute.py) and the executor's tests run it
where a rollout would only add noise.
"""

from __future__ import annotations

import time

from .._limits import MAX_BATCH_EPISODES
from ..exceptions import InputError
from ._registry import task

__all__ = ["echo"]


@task("execute.echo")
def echo(shared: dict, *, value, sleep: float = 0.0, fail: str | None = None):
    """``[value, shared["salt"]]`` after ``sleep`` s; ``fail``: refuse the batch with it."""
    if fail is not None:
        raise InputError(fail)
    if sleep:
        time.sleep(min(float(sleep), MAX_BATCH_EPISODES))
    return [value, shared.get("salt")]
