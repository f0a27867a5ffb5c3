"""Dependencies of the routers, as ``Annotated`` aliases."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import APIKeyHeader

from service.jobs import JobRunner
from service.settings import Settings, get_settings
from service.storage import Storage


async def get_storage(request: Request) -> Storage:
    return request.app.state.storage


async def get_runner(request: Request) -> JobRunner:
    return request.app.state.runner


#: Documents the key in OpenAPI; :class:`service.middleware.ApiKeyMiddleware` enforces it.
api_key_header = APIKeyHeader(
    name="X-API-Key",
    auto_error=False,
    description="Required on every route and the websocket when IDENT_API_KEY is set.",
)

SettingsDep = Annotated[Settings, Depends(get_settings)]
StorageDep = Annotated[Storage, Depends(get_storage)]
RunnerDep = Annotated[JobRunner, Depends(get_runner)]
ApiKeyDep = Depends(api_key_header)
