"""Where rollouts run: registered tasks mapped over episode batches, locally or on Ray.

The work that costs in this toolkit is rollouts (``eval``, ``table``,
``simtest``, ``replay --all``, ``fix --eval``). Each is cut into *batches*
(a policy, a world, a seed range), and an :class:`Executor` maps a
*registered task* over them:

* the local backend (the default): the driver's own process, or ``jobs``
  worker processes (``--jobs``);
* the Ray backend (``--executor ray [--ray-address ADDR]``, or
  ``RAY_ADDRESS``): Ray tasks on an existing cluster (``pip install
  'xain-verify[ray]'``).

What crosses to a worker is data, never code: the task's *name* (looked up in
the registry of the xain_verify module that registered it with :func:`task`),
a batch's plain arguments, and the run's shared values, each a plain value or
a file's bytes in a :class:`Load` that a registered :func:`loader` rebuilds
with the project's own bounded readers. A worker whose xain-verify or schemas
differ from the driver's refuses every batch.

Results come back in batch order, the same bit for bit on every backend and
any number of workers. A batch whose worker dies runs again (its result is
taken once); a batch a task refuses (bad input) stops the run with the first
error; Ctrl-C cancels what is left. With a journal, each batch's result is
appended as it finishes, and ``resume=True`` runs only the batches missing.

This package knows nothing of simulation: the packages that own a task
register it (``xain_verify.sim`` registers the evaluation episodes).

Examples
--------
>>> from xain_verify.execute import Batch, Executor, task
>>> @task("doc.add")
... def add(shared, *, a, b):
...     return a + b
>>> Executor().map("doc.add", [Batch({"a": 1, "b": 2}), Batch({"a": 3, "b": 4})])
[3, 7]
"""

from . import _echo  # noqa: F401  (registers execute.echo)
from ._data import Load, file_data, materialize, relocated
from ._executor import BACKENDS, Batch, Executor
from ._registry import loader, task

__all__ = [
    "BACKENDS",
    "Batch",
    "Executor",
    "Load",
    "file_data",
    "loader",
    "materialize",
    "relocated",
    "task",
]
