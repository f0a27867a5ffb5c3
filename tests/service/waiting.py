"""Waiting for an estimation job of a test client (TestClient or httpx.Client) to finish."""

from __future__ import annotations

import time

FINISHED = ("done", "failed", "interrupted", "cancelled")


def wait(client, job_id: str, timeout: float = 180.0, statuses=FINISHED) -> dict:
    """The job's record once its status is one of ``statuses`` (default :data:`FINISHED`;
    polled every 0.1 s).

    Raises
    ------
    AssertionError
        If it has not finished within ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    job = None
    while time.monotonic() < deadline:
        job = client.get(f"/estimates/{job_id}").json()
        if job["status"] in statuses:
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} is not {' or '.join(statuses)} after {timeout} s: {job}")
