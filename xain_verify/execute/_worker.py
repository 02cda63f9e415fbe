"""The one function every backend runs for a batch, in whatever process it lands.

:func:`run_batch` checks the worker's versions against the driver's, looks the
task up by name, loads the run's shared values once per process (cached by
the run's identity), runs the task on the batch and returns an *outcome*:
``{"result", "seconds", "worker"}``, or ``{"error", "exit_code"}`` for an
input the task refused (:class:`~xain_verify.exceptions.XainError`). Anything
else raised is a bug and propagates.
"""

from __future__ import annotations

import os
import socket
import time

from ..exceptions import XainError
from ._data import version_mismatch
from ._registry import lookup_loader, lookup_task

__all__ = ["run_batch"]

#: The shared values of the last run this process served: (run id, loaded values).
_SHARED: dict = {}


def _loaded(envelope: dict, shared: dict) -> dict:
    run = envelope["run"]
    if _SHARED.get("run") != run:
        _SHARED.clear()
        out = {}
        for key, spec in shared.items():
            if "loader" in spec:
                fn = lookup_loader(spec["loader"], spec["module"]).fn
                out[key] = fn(spec["data"])
            else:
                out[key] = spec["value"]
        _SHARED.update(run=run, values=out)
    return _SHARED["values"]


def run_batch(envelope: dict, shared, args: dict) -> dict:
    """Run one batch of the task ``envelope`` names; return its outcome.

    ``shared`` is the run's shared values as sent (plain specs), or, in the
    driver's own process, already the loaded values (a dict under ``"loaded"``).
    """
    t0 = time.perf_counter()
    refused = version_mismatch(envelope["versions"])
    if refused is not None:
        return {"error": refused, "exit_code": 2}
    try:
        task = lookup_task(envelope["task"], envelope["module"])
        values = shared["loaded"] if "loaded" in shared else _loaded(envelope, shared["specs"])
        result = task.fn(values, **args)
    except XainError as exc:
        return {"error": str(exc), "exit_code": int(exc.exit_code)}
    return {
        "result": result,
        "seconds": time.perf_counter() - t0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
