"""JSON request bodies decoded off the event loop, size and nesting checked first.

FastAPI decodes a JSON body with ``await request.json()`` on the event loop; routers built
with ``route_class=JSONRoute`` decode it in a worker thread with
:func:`ident_service.jsonsafe.loads` (``Limits.max_json_body_bytes``, ``max_json_depth``,
``max_json_members``); a body over a limit is a 413 or a 422 before :func:`json.loads` sees
it. A route can answer before its body is read at all (an unknown resource):
:func:`checked_before_the_body`.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Coroutine
from typing import Any

import anyio.to_thread
from fastapi import HTTPException, Request, Response
from fastapi.routing import APIRoute

from ident_service import jsonsafe


class ThreadedJSONRequest(Request):
    """A request whose :meth:`json` runs in a worker thread, with the limits of the app."""

    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            body = await self.body()
            limits = self.app.state.settings.limits
            decode = functools.partial(
                jsonsafe.loads,
                body,
                max_bytes=limits.max_json_body_bytes,
                max_depth=limits.max_json_depth,
                max_members=limits.max_json_members,
            )
            try:
                self._json = await anyio.to_thread.run_sync(decode)
            except jsonsafe.JSONLimitError as exc:
                if exc.kind == "syntax":  # FastAPI's own 422 for malformed JSON
                    raise json.JSONDecodeError(str(exc), "", 0) from None
                status = 413 if exc.kind == "size" else 422
                raise HTTPException(status_code=status, detail=f"request body: {exc}") from None
        return self._json


_CHECK_FIRST = "__ident_check_first__"


def checked_before_the_body(check: Callable[[Request], None]):
    """Mark an endpoint of a :class:`JSONRoute` so that ``check(request)`` runs before its body
    is read: a request for a resource the caller cannot have (``check`` raises, e.g. a 404) is
    answered at once, whatever it sends (the unread body is discarded, the connection kept).

    ``check`` is synchronous (it may query the database) and runs in a worker thread; the
    route's path parameters are in ``request.path_params``, not validated yet.
    """

    def mark(endpoint):
        setattr(endpoint, _CHECK_FIRST, check)
        return endpoint

    return mark


class JSONRoute(APIRoute):
    """An API route whose JSON body is decoded by :class:`ThreadedJSONRequest`, after the
    endpoint's :func:`checked_before_the_body` check if it has one."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        check = getattr(self.endpoint, _CHECK_FIRST, None)

        async def threaded(request: Request) -> Response:
            if check is not None:
                await anyio.to_thread.run_sync(check, request)
            return await handler(ThreadedJSONRequest(request.scope, request.receive))

        return threaded
