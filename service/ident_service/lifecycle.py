"""Cancelling and deleting jobs, and the estimates that stand in the way of a deletion."""

from __future__ import annotations

import logging
from typing import Annotated

from fastapi import Query

from ident_service.errors import Conflict
from ident_service.jobs import JobRunner, job_event
from ident_service.storage import Storage

log = logging.getLogger("ident_service.lifecycle")
CascadeQuery = Annotated[
    bool,
    Query(description="Also delete the estimates that use it (queued or running ones are "
          "cancelled first); without it, such estimates are a 409 that names them."),
]  # fmt: skip
#: Seconds a deletion waits for the worker of a cancelled job to stop.
STOP_WAIT_S = 10.0


def cancel_job(storage: Storage, runner: JobRunner, job_id: str) -> bool:
    """Cancel a queued or running job: the table first (nobody claims it or records its
    outcome), then this process's runner (drops it from its queue, stops its worker); False if
    the job was not queued or running."""
    if not storage.cancel(job_id):
        return False
    here = runner.cancel(job_id)  # queued or running in this process
    job_event(job_id, "cancelled", "cancelled by a request", in_this_process=here)
    return True


def delete_jobs(storage: Storage, runner: JobRunner, job_ids: list[str]) -> int:
    """Delete jobs, cancelling the unfinished ones first (and waiting, a few seconds at most,
    for their workers here to stop, so none writes into a removed folder); how many."""
    for job_id in job_ids:
        if cancel_job(storage, runner, job_id) and not runner.wait_stopped(job_id, STOP_WAIT_S):
            log.warning("the worker of cancelled job %s did not stop in %s s", job_id, STOP_WAIT_S)
    return storage.delete_jobs(job_ids)


def delete_jobs_of(
    storage: Storage, runner: JobRunner, job_ids: list[str], what: str, cascade: bool
) -> None:
    """Before deleting ``what`` (a log or robot), the estimates that use it: deleted with
    ``cascade``, else a :class:`Conflict` naming them."""
    if not job_ids:
        return
    if not cascade:
        more = f" and {len(job_ids) - 10} more" if len(job_ids) > 10 else ""
        shown = ", ".join(job_ids[:10]) + more
        raise Conflict(
            f"{what} is used by {len(job_ids)} estimate(s): {shown}; delete them first, or "
            "pass cascade=true to delete them with it"
        )
    delete_jobs(storage, runner, job_ids)
