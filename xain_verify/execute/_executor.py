"""The executor: a registered task mapped over batches, on a local or a Ray backend.

Results come back in batch order whatever order the batches finish in, and
each batch is a pure function of its arguments and the run's shared values
(every episode is reset with its own seed), so the results are the same, bit
for bit, on every backend and with any number of workers. What depends on the
backend is only where and when a batch runs.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from .._limits import MAX_JOBS
from ..exceptions import InputError, UndecidedError
from ._data import Load, check_plain, fingerprint, versions
from ._journal import Journal
from ._local import LocalBackend
from ._registry import lookup_loader, lookup_task

__all__ = ["BACKENDS", "Batch", "Executor"]

#: The backends, by their ``--executor`` name.
BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class Batch:
    """One unit of work: a task's plain arguments and the episodes they run (for progress).

    A batch's key is the fingerprint of its arguments and of the run's shared
    values (the policy's and world's bytes): the journal finds it by that key.
    """

    args: dict = field(default_factory=dict)
    episodes: int = 1


class Executor:
    """Map registered tasks over batches, in this process, a process pool or on Ray.

    Parameters
    ----------
    kind : {"local", "ray"}
        ``"local"``: this process (``jobs=1``) or ``jobs`` worker processes.
        ``"ray"``: Ray tasks on the cluster at ``address`` (else ``RAY_ADDRESS``,
        else a Ray started here with ``jobs`` CPUs, or all of them).
    jobs : int, optional
        Local worker processes (default 1); for a Ray started here, its CPUs.
    address : str, optional
        A Ray cluster's ``HOST:PORT``, ``ray://HOST:PORT`` or ``auto``.
    progress : bool, optional
        A progress bar over finished episodes on stderr; None (default): when
        stderr is a terminal.
    log : callable, optional
        Called with one JSON line per finished batch (its index, key, episodes,
        seconds, worker).

    Examples
    --------
    >>> from xain_verify.execute import Batch, Executor, task
    >>> @task("doc.square")
    ... def square(shared, *, x):
    ...     return x * x + shared["offset"]
    >>> with Executor() as ex:
    ...     ex.map("doc.square", [Batch({"x": k}) for k in range(4)], shared={"offset": 1})
    [1, 2, 5, 10]
    """

    def __init__(
        self,
        kind: str = "local",
        *,
        jobs: int | None = None,
        address: str | None = None,
        progress: bool | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        if kind not in BACKENDS:
            raise InputError(f"unknown executor {kind!r}", fix=f"use one of {', '.join(BACKENDS)}")
        if jobs is not None and (
            isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS
        ):
            raise InputError(f"jobs must be an integer in 1..{MAX_JOBS}, got {jobs!r}")
        if address is not None and kind != "ray":
            raise InputError("a Ray address needs the Ray executor", fix="add --executor ray")
        if kind == "ray":
            from ._ray import RayBackend

            self.backend = RayBackend(address=address, jobs=jobs)
        else:
            self.backend = LocalBackend(jobs=jobs or 1)
        self.kind = kind
        self.progress = progress
        self.log = log

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        # After Ctrl-C the process is about to end: a Ray started here ends with it (its
        # processes die with their parent), and a graceful shutdown would take seconds.
        if kind is not KeyboardInterrupt:
            self.close()

    def close(self) -> None:
        """Disconnect (a Ray started for this executor is shut down)."""
        self.backend.close()

    @property
    def in_process(self) -> bool:
        """Whether batches run in this process (the local backend with one job)."""
        return isinstance(self.backend, LocalBackend) and self.backend.jobs <= 1

    def map(
        self,
        task: str,
        batches: Sequence[Batch],
        *,
        shared: dict | None = None,
        journal=None,
        resume: bool = False,
        desc: str = "episodes",
    ) -> list:
        """Run the task ``task`` on every batch; its results, in batch order.

        Parameters
        ----------
        task : str
            A name registered with :func:`~xain_verify.execute.task` (its module
            imported).
        batches : sequence of Batch
        shared : dict, optional
            Values every batch reads: plain data, or :class:`Load` (rebuilt by
            a registered loader once per worker).
        journal : path, optional
            Append each finished batch's result here as it finishes.
        resume : bool
            Read ``journal`` first and run only the batches it does not hold.

        Raises
        ------
        InputError
            The first batch a task refused (exit 2), the rest cancelled; or a
            journal that is not this run's.
        """
        spec = lookup_task(task)
        specs, loaders = {}, {}
        for key, value in (shared or {}).items():
            if isinstance(value, Load):
                check_plain(value.data, f"shared {key!r}")
                if value.data is None and not (self.in_process and journal is None):
                    raise ValueError(f"shared {key!r} has no data to send or journal")
                entry = lookup_loader(value.loader) if value.data is not None else None
                module = entry and entry.module
                specs[key] = {"loader": value.loader, "module": module, "data": value.data}
                loaders[key] = (entry, value)
            else:
                check_plain(value, f"shared {key!r}")
                specs[key] = {"value": value}
        run = fingerprint({"task": task, "shared": specs})
        keys = []
        for b in batches:
            check_plain(b.args, "batch arguments")
            keys.append(fingerprint({"run": run, "args": b.args}))
        if len(set(keys)) != len(keys):
            raise ValueError("two batches with the same arguments would be counted twice")
        loaded = {}
        if self.in_process:
            loaded = {k: s["value"] for k, s in specs.items() if "value" in s}
            for key, (entry, value) in loaders.items():
                loaded[key] = value.local if value.local is not None else entry.fn(value.data)
        envelope = {"task": task, "module": spec.module, "versions": versions(), "run": run}

        book = None if journal is None else Journal(journal, task=task, run=run)
        done = {} if book is None or not resume else book.read(set(keys), spec.decode)
        results = {i: done[k] for i, k in enumerate(keys) if k in done}
        items = [(i, b.args) for i, b in enumerate(batches) if i not in results]
        total = sum(b.episodes for b in batches)
        from tqdm import tqdm

        bar = tqdm(
            total=total,
            initial=sum(batches[i].episodes for i in results),
            desc=desc,
            unit=" episodes",
            file=sys.stderr,
            disable=None if self.progress is None else not self.progress,
            dynamic_ncols=True,
        )
        t0 = time.perf_counter()
        if book is not None:
            book.start(keep=resume)
        stream = self.backend.run(envelope, specs, loaded, items)
        try:
            for i, outcome in stream:
                if "error" in outcome:
                    cls = InputError if outcome["exit_code"] == 2 else UndecidedError
                    raise cls(outcome["error"])
                results[i] = outcome["result"]
                if book is not None:
                    book.append(keys[i], spec.encode(outcome["result"]))
                bar.update(batches[i].episodes)
                if self.log is not None:
                    self.log(
                        json.dumps(
                            {
                                "event": "batch",
                                "task": task,
                                "batch": i,
                                "batches": len(batches),
                                "key": keys[i],
                                "episodes": batches[i].episodes,
                                "seconds": round(outcome["seconds"], 4),
                                "worker": outcome["worker"],
                                "elapsed": round(time.perf_counter() - t0, 3),
                            }
                        )
                    )
        finally:
            stream.close()
            bar.close()
            if book is not None:
                book.close()
        return [results[i] for i in range(len(batches))]
