"""``GET /health`` (readiness) and ``GET /health/live`` (liveness), answered on the event loop.

Readiness checks the database (``SELECT 1`` in a worker thread, at most
:data:`DATABASE_TIMEOUT_S`) and the job runner (its thread runs); a failing check answers 503
with the reason, so that a load balancer takes the instance out of rotation. Liveness only says
that the process answers.
"""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Response, status
from sqlalchemy import text
from starlette.concurrency import run_in_threadpool

import ident
from ident_service.deps import RunnerDep, StorageDep
from ident_service.schemas import Health, Liveness

#: the API key is documented on it where the app includes it (IDENT_PUBLIC_HEALTH off)
router = APIRouter(tags=["health"])
DATABASE_TIMEOUT_S = 2.0


def _select_one(storage) -> None:
    with storage.engine.connect() as connection:
        connection.execute(text("SELECT 1"))


async def _database_check(storage) -> str:
    try:
        await asyncio.wait_for(run_in_threadpool(_select_one, storage), DATABASE_TIMEOUT_S)
    except TimeoutError:
        return f"no answer within {DATABASE_TIMEOUT_S:g} s"
    except Exception as exc:  # any driver error: the reason, shortened
        return f"{type(exc).__name__}: {str(exc).splitlines()[0][:160] if str(exc) else ''}"
    return "ok"


@router.get(
    "/health",
    response_model=Health,
    responses={503: {"model": Health, "description": "A readiness check failed."}},
    summary="Readiness: the database and the job runner, and job counts",
)
async def health(storage: StorageDep, runner: RunnerDep, response: Response) -> Health:
    counts = runner.counts()
    checks = {
        "database": await _database_check(storage),
        "workers": "ok" if runner.alive() else "the job runner is stopped",
    }
    ready = all(value == "ok" for value in checks.values())
    if not ready:
        response.status_code = status.HTTP_503_SERVICE_UNAVAILABLE
    return Health(
        status="ok" if ready else "unavailable",
        version=ident.__version__,
        database=storage.engine.dialect.name,
        jobs_running=counts.get("running", 0),
        jobs_queued=counts.get("queued", 0),
        checks=checks,
    )


@router.get("/health/live", response_model=Liveness, summary="Liveness: the process answers")
async def live() -> Liveness:
    return Liveness(version=ident.__version__)
