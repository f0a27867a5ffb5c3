"""Dependencies of the routers, as ``Annotated`` aliases."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import APIKeyHeader
from starlette.requests import HTTPConnection

from ident_service.jobs import JobRunner
from ident_service.principals import Principal
from ident_service.settings import Settings, get_settings
from ident_service.storage import Storage


async def get_storage(request: Request) -> Storage:
    return request.app.state.storage


async def get_runner(request: Request) -> JobRunner:
    return request.app.state.runner


#: Documents the key in OpenAPI; :class:`ident_service.middleware.ApiKeyMiddleware` enforces it.
api_key_header = APIKeyHeader(
    name="X-API-Key",
    auto_error=False,
    description="Required on every route and the websocket when the service has keys "
    "(IDENT_API_KEY, IDENT_API_KEYS_FILE, IDENT_API_KEYS); the key names the principal.",
)


def _query_names(dependant) -> set[str]:
    """Names of the query parameters of a route and of its dependencies."""
    names = {p.alias for p in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


async def no_unknown_query(request: HTTPConnection) -> None:
    """422 for a query parameter an HTTP operation does not take (rather than ignoring it)."""
    if request.scope["type"] != "http":
        return  # the websocket takes ?api_key= (see ApiKeyMiddleware)
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None or not request.query_params:
        return
    known = _query_names(dependant)
    unknown = sorted(set(request.query_params) - known)
    if unknown:
        from ident_service.errors import BadRequest

        takes = f"it takes {sorted(known)}" if known else "it takes none"
        raise BadRequest(f"unknown query parameters {unknown[:5]}; {takes}")


SettingsDep = Annotated[Settings, Depends(get_settings)]
StorageDep = Annotated[Storage, Depends(get_storage)]
RunnerDep = Annotated[JobRunner, Depends(get_runner)]
ApiKeyDep = Depends(api_key_header)


def principal_of(connection: HTTPConnection) -> Principal | None:
    """Who the request's or websocket's key names (put on the scope by
    :class:`ident_service.middleware.ApiKeyMiddleware`); None on a service without keys
    (every resource visible)."""
    return connection.scope.get("state", {}).get("principal")


async def get_principal(connection: HTTPConnection) -> Principal | None:
    """The dependency form of :func:`principal_of`."""
    return principal_of(connection)


#: The request's principal (None: an open service); see :mod:`ident_service.ownership`.
PrincipalDep = Annotated[Principal | None, Depends(get_principal)]
