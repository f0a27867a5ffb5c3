"""Pure ASGI middleware: API-key check on every route and the websocket, upload size limit,
an unexpected error answered without closing the connection.

Both run before routing, so they cover every path (documentation and unknown paths
included) and reject a too-large body while it streams in, before it reaches the disk.
"""

from __future__ import annotations

import json
import logging

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ident_service.principals import PUBLIC, KeyRing, Principal

log = logging.getLogger("service")

API_KEY_HEADER = "x-api-key"
WS_UNAUTHORIZED = 4401


def _header(scope: Scope, name: bytes) -> bytes | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return value
    return None


async def _send_json(send: Send, status: int, body: dict, *, websocket: bool = False) -> None:
    payload = json.dumps(body).encode()
    prefix = "websocket.http.response" if websocket else "http.response"
    headers = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(payload)).encode()),
    ]
    if status == 401:
        headers.append((b"www-authenticate", b"ApiKey header=X-API-Key"))
    await send({"type": f"{prefix}.start", "status": status, "headers": headers})
    await send({"type": f"{prefix}.body", "body": payload})


class ApiKeyMiddleware:
    """Require ``X-API-Key: <key>`` on every HTTP request and websocket handshake.

    The key names a principal (:class:`~ident_service.principals.Principal`, found by
    :meth:`~ident_service.principals.KeyRing.identify`), put on the scope as
    ``scope["state"]["principal"]`` for the routes (``PrincipalDep``); a public path gets
    :data:`~ident_service.principals.PUBLIC`, which owns and sees nothing.

    Websocket clients that cannot set headers may pass ``?api_key=`` instead. A denied
    handshake gets an HTTP 401 where the server supports it, else the socket is accepted and
    closed with code 4401.

    ``public``: HTTP paths answered without the key (exactly these paths, GET and HEAD only);
    ``public_prefixes``: folders of such paths (the documentation's assets). The websocket is
    never public.
    """

    def __init__(
        self,
        app: ASGIApp,
        keyring: KeyRing,
        public: frozenset[str] = frozenset(),
        public_prefixes: tuple[str, ...] = (),
    ) -> None:
        self.app = app
        self.keyring = keyring
        self.public = public
        self.public_prefixes = public_prefixes

    def _public(self, scope: Scope) -> bool:
        if scope["type"] != "http" or scope.get("method") not in ("GET", "HEAD"):
            return False
        path = scope.get("path", "")
        return path in self.public or path.startswith(self.public_prefixes)

    def _principal(self, scope: Scope) -> Principal | None:
        """Who the request's key names; :data:`PUBLIC` on a public path; None: refused."""
        given = _header(scope, API_KEY_HEADER.encode())
        if given is None and scope["type"] == "websocket":
            from urllib.parse import parse_qs

            values = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("api_key")
            given = values[0].encode() if values else None
        found = self.keyring.identify(given) if given is not None else None
        if found is None and self._public(scope):
            return PUBLIC
        return found

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        principal = self._principal(scope)
        if principal is not None:
            # in place (outer middleware reads what the router adds); a new dict of state: the
            # server's lifespan state is not changed
            scope["state"] = {**scope.get("state", {}), "principal": principal}
            await self.app(scope, receive, send)
            return
        body = {
            "detail": "missing or invalid API key: send the header X-API-Key",
            "error": "Unauthorized",
        }
        if scope["type"] == "http":
            await _send_json(send, 401, body)
            return
        await receive()  # websocket.connect
        if "websocket.http.response" in scope.get("extensions", {}):
            await _send_json(send, 401, body, websocket=True)
        else:
            await send({"type": "websocket.accept"})
            await send(
                {"type": "websocket.close", "code": WS_UNAUTHORIZED, "reason": body["detail"][:120]}
            )


class _WatchedSend:
    """An ASGI ``send`` that records whether the response has started (then nothing else
    can be answered on it)."""

    def __init__(self, send: Send) -> None:
        self.send = send
        self.started = False

    async def __call__(self, message: Message) -> None:
        if message["type"] == "http.response.start":
            self.started = True
        await self.send(message)


class _TooLarge(HTTPException):
    """Raised from ``receive``; an HTTPException so that FastAPI's body parsing re-raises it."""

    def __init__(self, detail: str) -> None:
        super().__init__(status_code=413, detail=detail)


class BodySizeLimitMiddleware:
    """Answer 413 as soon as a request body grows past ``limit`` bytes.

    ``limit`` applies to the whole body; multipart framing adds a little to the file itself,
    so the limit is the file limit plus ``slack`` bytes.
    """

    def __init__(
        self, app: ASGIApp, limit: int, slack: int = 64 * 1024, json_limit: int | None = None
    ) -> None:
        self.app = app
        self.limit = limit + slack
        self.file_limit = limit
        self.json_limit = json_limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        body = {
            "detail": f"request body exceeds the upload limit of {self.file_limit} bytes "
            "(IDENT_MAX_UPLOAD_MB)",
            "error": "PayloadTooLarge",
        }
        length = _header(scope, b"content-length")
        limit = self.limit
        kind = (_header(scope, b"content-type") or b"").split(b";")[0].strip().lower()
        if self.json_limit is not None and kind.endswith(b"json"):
            limit = min(limit, self.json_limit)  # JSON is decoded in memory: its own limit
            body = {
                "detail": f"JSON body exceeds the limit of {limit} bytes "
                "(IDENT_MAX_JSON_BODY_BYTES)",
                "error": "PayloadTooLarge",
            }
        if length is not None and length.isdigit() and int(length) > limit:
            await _send_json(send, 413, body)
            return
        seen = 0

        async def counting_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise _TooLarge(body["detail"])
            return message

        watched = _WatchedSend(send)
        try:
            await self.app(scope, counting_receive, watched)
        except _TooLarge:
            if not watched.started:
                await _send_json(send, 413, body)


#: The body of a 500: the message says nothing of the error, the server log has it.
INTERNAL_ERROR = {
    "detail": "internal error; the server log has the details",
    "error": "InternalError",
}


class InternalErrorMiddleware:
    """Answer an unexpected exception of a route with a 500 JSON body, and keep the connection.

    Starlette's outermost handler sends its 500 and then re-raises, and uvicorn closes a
    connection whose application raised: the client's next request on that keep-alive
    connection is reset, and a request body not read yet turns the close into a TCP reset of
    the 500 itself. Installed innermost (just outside the exception handlers of the routes),
    this middleware logs the exception with its traceback and answers it; the server keeps
    the connection, and the outer middleware (metrics, request log) see an ordinary 500.
    An exception after the response started is re-raised (nothing can be answered then).
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        watched = _WatchedSend(send)
        try:
            await self.app(scope, receive, watched)
        except HTTPException:
            raise  # the upload limit's, raised from receive: BodySizeLimitMiddleware answers it
        except Exception:
            if watched.started:
                raise
            log.exception("internal error on %s %s", scope.get("method"), scope.get("path"))
            await _send_json(send, 500, INTERNAL_ERROR)
