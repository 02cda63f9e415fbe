"""The Ray backend: batches as Ray tasks on an existing cluster or a local one.

Where it connects: ``address`` (``--ray-address``), else ``RAY_ADDRESS``, else a
Ray instance started on this machine for the run (``num_cpus`` = ``jobs``).
An address is probed with a plain TCP connection first (5 s), so an
unreachable cluster is one line naming it within seconds, not Ray's long retry.

The run's shared values go into the object store once (``ray.put``); each
task gets that reference and one batch's arguments, all plain data. Only
:func:`~xain_verify.execute._worker.run_batch` runs remotely (Ray ships it by
reference: the workers import it from their own xain-verify). A task whose
worker or node dies is retried by Ray (``max_retries``); a task that raised is
not (``retry_exceptions=False``): a refused input is final.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator

from ..exceptions import InputError, UndecidedError
from ._worker import run_batch

__all__ = ["MAX_RETRIES", "RayBackend", "import_ray"]

#: Retries of a task whose worker or node died.
MAX_RETRIES = 4
#: Seconds to wait for an address to accept a TCP connection.
PROBE_TIMEOUT = 5.0


def import_ray():
    """``ray``, or the one line saying which extra provides it."""
    try:
        import ray
    except ImportError:
        raise InputError(
            "--executor ray needs Ray, which is not installed",
            fix="install `xain-verify[ray]` (pip install 'xain-verify[ray]')",
        ) from None
    return ray


def _probe(address: str) -> None:
    """Refuse an address nothing listens on, within :data:`PROBE_TIMEOUT` seconds."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise InputError(
            f"--ray-address {address!r} is not HOST:PORT (or ray://HOST:PORT)",
            fix="give the head node's address, e.g. 10.0.0.5:6379",
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_TIMEOUT).close()
    except OSError as exc:
        raise InputError(
            f"cannot reach the Ray cluster at {address} ({exc.strerror or exc})",
            fix="start it with `ray start --head`, or check --ray-address / RAY_ADDRESS",
        ) from None


class RayBackend:
    """Batches as Ray tasks; ``address`` None: ``RAY_ADDRESS``, else a local Ray."""

    name = "ray"

    def __init__(self, *, address: str | None = None, jobs: int | None = None) -> None:
        self.ray = import_ray()
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        self.started = False
        if self.ray.is_initialized():  # this process is connected already: that cluster
            here = self.ray.get_runtime_context().gcs_address
            if self.address not in (None, "auto", here):
                raise InputError(
                    f"this process is connected to the Ray cluster at {here}, not {self.address}",
                    fix="use one cluster per process",
                )
            return
        if self.address is not None:
            _probe(self.address)
        kwargs = dict(
            address=self.address,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=True,
            logging_level="ERROR",
        )
        if self.address is None and jobs is not None:
            kwargs["num_cpus"] = jobs
        try:
            self.ray.init(**kwargs)
        except (ConnectionError, TimeoutError, RuntimeError) as exc:
            where = self.address or "a local Ray instance"
            raise InputError(
                f"cannot connect to the Ray cluster at {where} ({str(exc)[:200]})",
                fix="start it with `ray start --head`, or check --ray-address / RAY_ADDRESS",
            ) from None
        self.started = True

    @property
    def workers(self) -> int:
        return max(1, int(self.ray.cluster_resources().get("CPU", 1)))

    def close(self) -> None:
        if self.started and self.ray.is_initialized():
            self.ray.shutdown()
        self.started = False

    def run(self, envelope, specs, loaded, items) -> Iterator[tuple[int, dict]]:
        """Yield ``(index, outcome)`` for each ``(index, args)`` of ``items`` as it finishes."""
        ray = self.ray
        remote = ray.remote(run_batch).options(
            num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False
        )
        shared = ray.put({"specs": specs})
        refs = {remote.remote(envelope, shared, args): i for i, args in items}
        try:
            while refs:
                pending = list(refs)
                done, rest = ray.wait(pending, num_returns=1, timeout=0.2)
                if done and rest:  # and every other batch finished meanwhile, in one call
                    done += ray.wait(rest, num_returns=len(rest), timeout=0)[0]
                for ref in done:
                    i = refs.pop(ref)
                    yield i, self._outcome(ref)
        finally:
            for ref in refs:  # Ctrl-C or a final error: stop the rest now
                ray.cancel(ref, force=True, recursive=True)

    def _outcome(self, ref) -> dict:
        ray = self.ray
        try:
            return ray.get(ref)
        except ray.exceptions.RayTaskError as exc:
            raise exc.as_instanceof_cause() from None
        except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError) as exc:
            raise UndecidedError(
                f"a batch's worker died {MAX_RETRIES + 1} times ({type(exc).__name__}); "
                "nothing was written"
            ) from None


def local_cluster(*, nodes: int = 2, cpus: int = 1, patience: float = 240.0):
    """A local multi-node Ray cluster (``ray.cluster_utils.Cluster``) for tests and benchmarks.

    On a loaded machine a starting node's raylet can take longer than Ray's
    hard-coded 30 s to register with the GCS, and the node fails to start.
    Ray's start-up loop looks the node up through one function; it is wrapped
    here so that the lookup keeps asking for ``patience`` seconds (a quiet
    machine never waits), and a start that still fails is tried again, twice.
    """
    import ray._private.services as services
    from ray.cluster_utils import Cluster

    if not getattr(services.get_node, "_patient", False):
        get_node = services.get_node

        def patient(gcs_address, node_id):
            end = time.monotonic() + patience
            while True:
                try:
                    return get_node(gcs_address, node_id)
                except RuntimeError:
                    if time.monotonic() > end:
                        raise
                    time.sleep(0.5)

        patient._patient = True
        services.get_node = patient
    for attempt in range(3):
        cluster = Cluster(initialize_head=False)
        try:
            for _ in range(nodes):
                cluster.add_node(num_cpus=cpus, include_dashboard=False)
            cluster.wait_for_nodes()
            return cluster
        except Exception:
            cluster.shutdown()
            if attempt == 2:
                raise
    raise AssertionError("unreachable")  # pragma: no cover
