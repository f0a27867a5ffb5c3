"""``GET /health``: answered on the event loop, so it stays fast while threads work."""

from __future__ import annotations

from fastapi import APIRouter

import ident
from ident_service.deps import RunnerDep, StorageDep
from ident_service.schemas import Health

#: the API key is documented on it where the app includes it (IDENT_PUBLIC_HEALTH off)
router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health, summary="Liveness and job counts")
async def health(storage: StorageDep, runner: RunnerDep) -> Health:
    counts = runner.counts()
    return Health(
        version=ident.__version__,
        database=storage.engine.dialect.name,
        jobs_running=counts.get("running", 0),
        jobs_queued=counts.get("queued", 0),
    )
