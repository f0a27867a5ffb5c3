"""Estimation jobs: run in worker processes, tracked in the job table.

The event loop never computes: a job is submitted to a
:class:`concurrent.futures.ProcessPoolExecutor` (``spawn`` context, so workers start clean
whatever threads the server runs) and its completion callback writes the result row. The
table is the truth: a job that was queued or running when the service stopped is marked
``interrupted`` at the next start and can be re-run.
"""

from __future__ import annotations

import logging
import multiprocessing
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from sqlalchemy import func, select

from service.storage import JobRow, Storage
from service.storage.tables import utcnow
from service.worker import run_job

log = logging.getLogger("service.jobs")


class JobRunner:
    """Submits jobs to worker processes and records their outcome.

    Parameters
    ----------
    storage : Storage
    workers : int
        Size of the process pool.
    """

    job = staticmethod(run_job)  # what runs a job spec (service.cluster.DaskRunner: on Dask)

    def __init__(self, storage: Storage, workers: int = 1) -> None:
        self.storage = storage
        self.workers = workers
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._futures: dict[str, Future] = {}

    def _executor(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(
                    max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")
                )
            return self._pool

    def submit(self, job_id: str, spec: dict[str, Any]) -> None:
        """Queue ``job_id`` (already in the table with status ``queued``)."""
        try:
            future = self._executor().submit(self.job, spec)
        except (BrokenProcessPool, RuntimeError):
            with self._lock:
                self._pool = None
            future = self._executor().submit(self.job, spec)
        with self._lock:
            self._futures[job_id] = future
        future.add_done_callback(lambda f, job_id=job_id: self._finished(job_id, f))

    def _finished(self, job_id: str, future: Future) -> None:
        with self._lock:
            self._futures.pop(job_id, None)
        if future.cancelled():
            return  # shutdown: stays queued/running, marked interrupted at the next start
        try:
            outcome = future.result()
        except BrokenProcessPool as exc:
            with self._lock:
                self._pool = None
            outcome = {
                "status": "failed",
                "error": f"the worker process died: {exc}",
                "error_type": "WorkerCrashed",
            }
        except Exception as exc:  # a bug in the worker; record it rather than lose the job
            log.exception("job %s raised", job_id)
            outcome = {
                "status": "failed",
                "error": f"internal error: {exc}",
                "error_type": type(exc).__name__,
            }
        try:
            with self.storage.session() as s:
                row = s.get(JobRow, job_id)
                if row is None:
                    return
                row.status = outcome["status"]
                row.result = outcome.get("estimate")
                row.error = outcome.get("error")
                row.error_type = outcome.get("error_type")
                row.figures = outcome.get("figures", [])
                row.started_at = outcome.get("started_at") or row.started_at
                row.duration_s = outcome.get("duration_s")
                row.finished_at = utcnow()
        except Exception:  # database gone during shutdown
            log.exception("could not record the outcome of job %s", job_id)

    def is_running(self, job_id: str) -> bool:
        """Whether a worker is executing ``job_id`` right now."""
        with self._lock:
            future = self._futures.get(job_id)
        return future is not None and future.running()

    def counts(self) -> dict[str, int]:
        with self.storage.session() as s:
            rows = s.execute(select(JobRow.status, func.count()).group_by(JobRow.status)).all()
        return {status: int(n) for status, n in rows}

    def wait(self, timeout: float | None = None) -> None:
        """Block until every submitted job has finished (tests, shutdown)."""
        from concurrent.futures import wait

        with self._lock:
            futures = list(self._futures.values())
        wait(futures, timeout=timeout)

    def shutdown(self) -> None:
        """Stop at once: queued jobs are cancelled and running workers terminated.

        Their rows stay ``queued``/``running`` and are marked ``interrupted`` (here, by the
        caller, and again at the next start), so nothing finishes behind the table's back.
        """
        with self._lock:
            pool, self._pool = self._pool, None
            self._futures.clear()
        if pool is None:
            return
        processes = list(getattr(pool, "_processes", {}).values())  # no public API for this
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5)
