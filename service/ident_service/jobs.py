"""Estimation jobs: run in worker processes, tracked in the job table.

The event loop never computes. Each of the ``workers`` *slots* is a one-process
:class:`~concurrent.futures.ProcessPoolExecutor` (``spawn``, so workers start clean whatever
threads the server runs) that runs one job at a time; the queue is the runner's own. So a worker
that crashes, or is stopped for running past ``max_job_seconds``, fails its own job only, and
its slot gets a new process for the next job.

The table is the truth. A job is owned by the server process that queued it
(:mod:`ident_service.owner`): the runner's thread renews the heartbeat of its jobs, moves a job to
``running`` with an atomic claim just before a worker starts it, and writes the outcome only if it
still owns the job. A job is marked ``interrupted`` by its owner's shutdown, or by any process
once the owner is gone (dead on this host, or silent for ``stale_after_s``); it can be re-run.
Workers die with their server (:mod:`ident_service.worker_process`).

A job is cancelled in the table first (:meth:`~ident_service.storage.Storage.cancel`): a queued
one is then never claimed, and the owner stops the worker of a running one, at once when the
cancel reached it (:meth:`JobRunner.cancel`) or at its next heartbeat when it came through
another server process; a cancelled job's outcome is never recorded.
"""

from __future__ import annotations

import collections
import logging
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from ident_service.owner import this_process
from ident_service.storage import Storage
from ident_service.worker import run_job
from ident_service.worker_process import init_worker, ready

log = logging.getLogger("ident_service.jobs")
events = logging.getLogger("ident_service.jobs.events")


def job_event(job_id: str, status: str, reason: str | None = None, **fields: Any) -> None:
    """One log line (a JSON object, :mod:`ident_service.requestlog`) for a job's change of
    state: ``{"event": "job", "job_id", "status", "reason", ...}``."""
    record = {"event": "job", "job_id": job_id, "status": status, "reason": reason, **fields}
    level = logging.WARNING if status in ("failed", "interrupted") else logging.INFO
    events.log(level, "job %s %s", job_id, status, extra={"fields": record})


@dataclass
class _Slot:
    """One worker process and the job it runs (if any)."""

    index: int
    scratch: str | None = None  # the worker's temporary folder (under the data folder)
    pool: ProcessPoolExecutor | None = None
    job_id: str | None = None
    started: float = 0.0
    timed_out: bool = False
    cancelled: bool = False
    future: Future | None = field(default=None, repr=False)
    warm: Future | None = field(default=None, repr=False)

    def executor(self, on_warm) -> ProcessPoolExecutor:
        """The slot's pool, a new one (spawned and warming up) after a crash or a kill."""
        if self.pool is None:
            self.pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=init_worker,
                initargs=(os.getpid(), self.scratch),
            )
            self.warm = self.pool.submit(ready)  # spawned now, from the runner's own thread
            self.warm.add_done_callback(on_warm)
        return self.pool

    def is_free(self) -> bool:
        """No job, and the worker (if any) has finished its start-up imports."""
        return self.job_id is None and (self.warm is None or self.warm.done())

    def kill(self) -> None:
        """Stop the worker at once; its pool is replaced at the next job."""
        pool, self.pool = self.pool, None
        if pool is None:
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())  # no public API
        for process in processes:
            if process.is_alive():
                process.kill()
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.join(timeout=5)


class JobRunner:
    """Runs queued jobs in worker processes and records their outcome.

    Parameters
    ----------
    storage : Storage
    workers : int
        Worker processes (jobs that run at once).
    max_job_seconds : float
        A job running longer is stopped and fails with ``JobTimeout``.
    heartbeat_s, stale_after_s : float
        Seconds between two heartbeats; silence after which another owner is gone.
    """

    job = staticmethod(run_job)  # what runs a job spec (ident_service.cluster.DaskRunner: on Dask)

    def __init__(
        self,
        storage: Storage,
        workers: int = 1,
        *,
        max_job_seconds: float = 3600.0,
        heartbeat_s: float = 2.0,
        stale_after_s: float = 30.0,
    ) -> None:
        self.storage = storage
        self.owner = this_process().id
        self.max_job_seconds = max_job_seconds
        self.heartbeat_s = heartbeat_s
        self.stale_after_s = stale_after_s
        scratch = str(storage.blobs.tmp)  # a worker killed mid-job leaves its files there
        self._slots = [_Slot(i, scratch) for i in range(workers)]
        self._queue: collections.deque[tuple[str, dict[str, Any]]] = collections.deque()
        self._cv = threading.Condition()
        self._stopping = False
        self._counts: dict[str, int] = storage.job_counts()
        self._thread = threading.Thread(target=self._loop, name="ident-jobs", daemon=True)
        self._thread.start()

    # -- API -----------------------------------------------------------------------------------
    def submit(self, job_id: str, spec: dict[str, Any]) -> None:
        """Queue ``job_id`` (in the table with status ``queued`` and this runner as owner)."""
        with self._cv:
            self._queue.append((job_id, spec))
            self._counts["queued"] = self._counts.get("queued", 0) + 1
            self._cv.notify_all()
        job_event(job_id, "queued", "submitted", owner=self.owner)

    def counts(self) -> dict[str, int]:
        """Jobs per status in the table (all owners), at most ``heartbeat_s`` old."""
        return dict(self._counts)

    def alive(self) -> bool:
        """Whether the runner's thread runs (it dispatches jobs and renews their heartbeats)."""
        return self._thread.is_alive() and not self._stopping

    def is_running(self, job_id: str) -> bool:
        """Whether a worker of this process is executing ``job_id`` right now."""
        return any(slot.job_id == job_id for slot in self._slots)

    def cancel(self, job_id: str) -> bool:
        """Drop ``job_id`` from the queue, or have its worker stopped; whether it was here.

        Call it after :meth:`~ident_service.storage.Storage.cancel`: the table says the job is
        cancelled, so neither this runner nor another claims it or records its outcome.
        """
        with self._cv:
            queued = [entry for entry in self._queue if entry[0] == job_id]
            for entry in queued:
                self._queue.remove(entry)
            slot = next((slot for slot in self._slots if slot.job_id == job_id), None)
            if slot is not None:
                slot.cancelled = True
            self._cv.notify_all()
        return bool(queued) or slot is not None

    def wait_stopped(self, job_id: str, timeout: float = 10.0) -> bool:
        """Block until no worker of this process runs ``job_id``; False on timeout."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while self.is_running(job_id):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cv.wait(timeout=left)
        return True

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the queue is empty and no job runs here (tests); False on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cv:
            while self._queue or any(slot.job_id for slot in self._slots):
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._cv.wait(timeout=left)
        return True

    def shutdown(self) -> list[str]:
        """Stop at once: workers are killed; this process's unfinished jobs become interrupted."""
        with self._cv:
            self._stopping = True
            self._queue.clear()
            self._cv.notify_all()
        self._thread.join(timeout=10)
        for slot in self._slots:
            slot.kill()
        interrupted = self.storage.interrupt_owned(self.owner)
        for job_id in interrupted:
            job_event(job_id, "interrupted", "the server shut down while the job was unfinished")
        return interrupted

    # -- the runner's thread -------------------------------------------------------------------
    def _loop(self) -> None:
        beat = 0.0
        while True:
            with self._cv:
                if self._stopping:
                    return
                self._dispatch()
                self._cv.wait(timeout=min(0.5, self.heartbeat_s))
                if self._stopping:
                    return
            self._enforce_time_limit()
            self._stop_cancelled()
            if time.monotonic() - beat >= self.heartbeat_s:
                beat = time.monotonic()
                self._beat()

    def _beat(self) -> None:
        try:
            self.storage.heartbeat(self.owner)
            orphans = self.storage.interrupt_orphans(self.stale_after_s)
            if orphans:
                log.warning("jobs of processes that are gone marked interrupted: %s", orphans)
            for job_id in orphans:
                job_event(job_id, "interrupted", "the server process that owned it is gone")
            self._mark_cancelled_elsewhere()
            self._counts = self.storage.job_counts()
        except Exception:  # the database is unreachable for a moment: try again next beat
            log.exception("job heartbeat failed")

    def _dispatch(self) -> None:
        """Start queued jobs on free slots (called holding the condition)."""
        for slot in self._slots:
            if not self._queue:
                break
            self._executor_of(slot)  # a worker warming up for the next job
            if not slot.is_free():
                continue
            job_id, spec = self._queue.popleft()
            try:
                claimed = self.storage.claim(job_id, self.owner)
            except Exception:
                log.exception("could not claim job %s", job_id)
                claimed = False
            if not claimed:  # re-run elsewhere, or interrupted meanwhile: not ours to run
                continue
            job_event(job_id, "running", "claimed by a worker", worker=slot.index)
            slot.job_id, slot.started, slot.timed_out = job_id, time.monotonic(), False
            slot.cancelled = False
            try:
                future = self._executor_of(slot).submit(self.job, spec)
            except (BrokenProcessPool, RuntimeError):  # its last worker died: a new one
                slot.kill()
                future = self._executor_of(slot).submit(self.job, spec)
            slot.future = future
            future.add_done_callback(
                lambda f, slot=slot, job_id=job_id: self._done(slot, job_id, f)
            )
        self._counts = {**self._counts, "queued": len(self._queue)}

    def _executor_of(self, slot: _Slot):
        """Where ``slot`` runs its job: its own worker process (a Dask runner: the cluster)."""
        return slot.executor(self._wake)

    def _wake(self, _future: Future | None = None) -> None:
        with self._cv:
            self._cv.notify_all()

    def _enforce_time_limit(self) -> None:
        now = time.monotonic()
        for slot in self._slots:
            if slot.job_id is not None and now - slot.started > self.max_job_seconds:
                if not slot.timed_out:
                    log.warning(
                        "job %s exceeded %s s: its worker is stopped",
                        slot.job_id,
                        self.max_job_seconds,
                    )
                    slot.timed_out = True
                    self._kill(slot)

    def _mark_cancelled_elsewhere(self) -> None:
        """Flag the running jobs cancelled in the table through another server process."""
        running = {slot.job_id: slot for slot in self._slots if slot.job_id is not None}
        for job_id in self.storage.cancelled_among(list(running)):
            running[job_id].cancelled = True

    def _stop_cancelled(self) -> None:
        """Stop the worker of each cancelled job (once; its slot is freed by :meth:`_done`)."""
        for slot in self._slots:
            if slot.job_id is not None and slot.cancelled and slot.future is not None:
                log.info("job %s cancelled: its worker is stopped", slot.job_id)
                future, slot.future = slot.future, None
                self._kill(slot, future)

    def _kill(self, slot: _Slot, future: Future | None = None) -> None:
        """Stop the worker that runs ``slot``'s job (a Dask runner: cancel its task)."""
        slot.kill()

    def _done(self, slot: _Slot, job_id: str, future: Future) -> None:
        outcome = self._outcome(slot, job_id, future)
        if outcome is not None:
            try:
                if self.storage.finish(job_id, self.owner, outcome):
                    job_event(job_id, outcome.get("status", "done"), outcome.get("error"),
                              error_type=outcome.get("error_type"))  # fmt: skip
            except Exception:  # database gone during shutdown
                log.exception("could not record the outcome of job %s", job_id)
        with self._cv:
            if slot.job_id == job_id:
                slot.job_id, slot.future = None, None
            self._cv.notify_all()

    def _outcome(self, slot: _Slot, job_id: str, future: Future) -> dict[str, Any] | None:
        if self._stopping:
            return None  # shutdown: marked interrupted by shutdown()
        if slot.cancelled:
            return None  # cancelled in the table already; its outcome is not recorded
        error = None if future.cancelled() else future.exception()
        if future.cancelled() or isinstance(error, BrokenProcessPool):
            if slot.timed_out:
                return {
                    "status": "failed",
                    "error": f"the job ran longer than the limit of {self.max_job_seconds:g} s "
                    "(IDENT_MAX_JOB_SECONDS) and was stopped",
                    "error_type": "JobTimeout",
                }
            log.error("the worker of job %s died", job_id)
            return {
                "status": "failed",
                "error": "the worker process died while running this job (other jobs are "
                "not affected); POST /estimates/{id}/rerun runs it again",
                "error_type": "WorkerCrashed",
            }
        if error is not None:  # a bug in the worker; record it rather than lose the job
            log.error("job %s raised %r", job_id, error)
            return {
                "status": "failed",
                "error": f"internal error: {type(error).__name__}",
                "error_type": type(error).__name__,
            }
        return future.result()
