"""The local backend: the driver's own process (``jobs=1``) or a process pool.

The pool is :class:`concurrent.futures.ProcessPoolExecutor`: each worker
receives the run's shared values once (as plain data, loaded there by the
registered loaders) and then one batch's arguments per task. A worker that
dies (killed, out of memory) breaks the pool; the batches not yet finished run
again in a new pool, at most :data:`RETRIES` times, and a batch's result is
taken once, so no episode is lost or counted twice.
"""

from __future__ import annotations

from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from ..exceptions import UndecidedError
from ._worker import run_batch

__all__ = ["RETRIES", "LocalBackend"]

#: New pools after a worker died, per run.
RETRIES = 3

_POOL: dict = {}


def _init(envelope, specs) -> None:
    _POOL.update(envelope=envelope, shared={"specs": specs})


def _run(args: dict) -> dict:
    return run_batch(_POOL["envelope"], _POOL["shared"], args)


class LocalBackend:
    """Batches in this process (``jobs=1``) or in ``jobs`` worker processes."""

    name = "local"

    def __init__(self, *, jobs: int = 1) -> None:
        self.jobs = jobs

    @property
    def workers(self) -> int:
        return self.jobs

    def close(self) -> None:
        pass

    def run(self, envelope, specs, loaded, items) -> Iterator[tuple[int, dict]]:
        """Yield ``(index, outcome)`` for each ``(index, args)`` of ``items`` as it finishes."""
        if self.jobs <= 1:
            for i, args in items:
                yield i, run_batch(envelope, {"loaded": loaded}, args)
            return
        pending = dict(items)
        for _attempt in range(RETRIES + 1):
            pool = ProcessPoolExecutor(
                max_workers=min(self.jobs, len(pending)),
                initializer=_init,
                initargs=(envelope, specs),
            )
            try:
                futures = {pool.submit(_run, args): i for i, args in pending.items()}
                while futures:
                    done, _ = wait(futures, timeout=0.2, return_when=FIRST_COMPLETED)
                    for f in done:
                        i = futures.pop(f)
                        outcome = f.result()  # BrokenProcessPool: a worker died
                        del pending[i]
                        yield i, outcome
                return
            except BrokenProcessPool:
                continue
            finally:
                _stop(pool)
        raise UndecidedError(
            f"worker processes died {RETRIES + 1} times; {len(pending)} batches unfinished "
            "(out of memory?); nothing was written"
        )


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (Ctrl-C must not wait for them)."""
    # ProcessPoolExecutor has no public way to end running workers before Python 3.14
    # (terminate_workers); its process table is the way until then. Taken before
    # shutdown, which drops it.
    workers = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in workers:
        p.terminate()
    for p in workers:
        p.join(timeout=1.0)
