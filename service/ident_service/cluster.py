"""Estimation jobs on a Dask cluster (``IDENT_DASK_SCHEDULER``): :class:`DaskRunner`.

The job table stays the truth, in the service's database: :class:`DaskRunner` is the
:class:`~ident_service.jobs.JobRunner` (same recording of outcomes, same states) with a Dask
scheduler in place of the local process pool. A job is one task on the cluster
(:func:`run_cluster_job`) that fans its logs out to the workers
(:func:`~ident.identification.distributed.identify_on_cluster`: one task per log, a tree of
merges) and solves; the workers read the stored logs, so they must see the service's data
folder (a shared volume, see ``deploy/compose.yaml``). Tasks are pure and keyed: the scheduler
reruns the tasks of a lost worker (the job task too), so a job survives a worker restart.

Without the setting nothing here is imported (:func:`make_runner` picks the process pool).
"""

from __future__ import annotations

import concurrent.futures
import logging
import threading
import uuid
from typing import Any

from ident_service.jobs import JobRunner
from ident_service.settings import Settings
from ident_service.storage import Storage
from ident_service.worker import run_job

log = logging.getLogger("ident_service.cluster")
RETRIES = 2
CONNECT_TIMEOUT_S = 10.0


def make_runner(storage: Storage, settings: Settings) -> JobRunner:
    """A :class:`DaskRunner` when ``settings.dask_scheduler`` is set, else the process pool."""
    timing = {
        "max_job_seconds": settings.limits.max_job_seconds,
        "heartbeat_s": settings.heartbeat_s,
        "stale_after_s": settings.stale_after_s,
    }
    if settings.dask_scheduler:
        return DaskRunner(storage, settings.dask_scheduler, **timing)
    return JobRunner(storage, settings.workers, **timing)


def run_cluster_job(spec: dict[str, Any]) -> dict[str, Any]:
    """The job task on a Dask worker: :func:`~ident_service.worker.run_job` with the logs fanned out
    to the cluster (the task leaves the worker's thread pool while it waits for them)."""
    from distributed import worker_client

    with worker_client() as client:
        return run_job(spec, client=client)


class DaskExecutor(concurrent.futures.Executor):
    """A :class:`concurrent.futures.Executor` whose work runs as tasks of a Dask scheduler.

    The futures it returns carry the task's key (``dask_key``); an unreachable scheduler
    gives a job outcome ``failed`` (the job can be re-run), not an exception in the route.

    Parameters
    ----------
    address : str
        ``tcp://host:port``.
    retries : int
        Reruns of a task that raised (a lost worker's tasks are rerun by the scheduler).
    """

    def __init__(self, address: str, retries: int = RETRIES) -> None:
        self.address = address
        self.retries = retries
        self._lock = threading.Lock()
        self._client: Any = None
        self._running: dict[str, tuple[Any, concurrent.futures.Future]] = {}

    @property
    def client(self) -> Any:
        """The :class:`distributed.Client`, connected on first use."""
        with self._lock:
            if self._client is None:
                from distributed import Client

                self._client = Client(self.address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
            return self._client

    def submit(self, fn, /, *args, **kwargs) -> concurrent.futures.Future:
        outer: concurrent.futures.Future = concurrent.futures.Future()
        outer.dask_key = key = f"ident-job-{uuid.uuid4().hex}"
        try:
            inner = self.client.submit(fn, *args, key=key, retries=self.retries, pure=False,
                                       **kwargs)  # fmt: skip
        except (OSError, TimeoutError) as exc:
            outer.set_result(
                {
                    "status": "failed",
                    "error": f"the Dask scheduler at {self.address} cannot be reached: {exc}",
                    "error_type": "ClusterUnavailable",
                }
            )
            return outer
        with self._lock:
            self._running[key] = (inner, outer)
        inner.add_done_callback(lambda done: self._copy(key, done, outer))
        return outer

    def _copy(self, key: str, inner: Any, outer: concurrent.futures.Future) -> None:
        with self._lock:
            self._running.pop(key, None)
        if not outer.set_running_or_notify_cancel():
            return  # cancelled at shutdown
        try:
            outer.set_result(inner.result())
        except BaseException as exc:  # the task's or the cluster's error, for JobRunner
            outer.set_exception(
                exc if isinstance(exc, Exception) else RuntimeError(f"the cluster: {exc!r}")
            )

    def cancel_task(self, key: str) -> bool:
        """Cancel the task ``key`` on the cluster (a cancelled job); whether it was known."""
        with self._lock:
            entry = self._running.get(key)
        if entry is None:
            return False
        entry[0].cancel()
        return True

    def running_keys(self) -> set[str]:
        """Keys of the tasks that a worker is executing now."""
        processing = self.client.processing()
        return {str(k) for keys in processing.values() for k in keys}

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            running, self._running = list(self._running.values()), {}
            client, self._client = self._client, None
        for inner, outer in running:
            outer.cancel()
            if cancel_futures and client is not None:
                inner.cancel()
        if client is not None:
            client.close()


class DaskRunner(JobRunner):
    """The job runner with a Dask scheduler in place of the process pool.

    Parameters
    ----------
    storage : Storage
    address : str
        ``tcp://host:port`` of the scheduler.
    """

    job = staticmethod(run_cluster_job)

    def __init__(self, storage: Storage, address: str, **timing: float) -> None:
        self.address = address
        self.dask = DaskExecutor(address)  # connects on the first job
        super().__init__(storage, workers=1, **timing)

    def _executor_of(self, slot) -> DaskExecutor:
        return self.dask

    def is_running(self, job_id: str) -> bool:
        """Whether a worker of the cluster is executing ``job_id`` right now."""
        with self._cv:
            future = next((s.future for s in self._slots if s.job_id == job_id), None)
        if future is None or future.done():
            return False
        try:
            return future.dask_key in self.dask.running_keys()
        except (OSError, TimeoutError):
            return False

    def _kill(self, slot, future=None) -> None:
        """A cancelled job's task is cancelled on the cluster (an over-time one runs on: a
        task cannot be stopped from outside, as before)."""
        key = getattr(future or slot.future, "dask_key", None)
        if slot.cancelled and key is not None:
            self.dask.cancel_task(key)

    def shutdown(self) -> list[str]:
        """Cancel the jobs on the cluster (their rows are marked interrupted) and disconnect."""
        interrupted = super().shutdown()
        self.dask.shutdown(wait=False, cancel_futures=True)
        return interrupted
