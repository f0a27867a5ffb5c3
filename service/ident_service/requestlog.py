"""Request ids and one structured (JSON) log line per request.

:class:`RequestLogMiddleware` gives every HTTP request and websocket session an id: the
client's ``X-Request-ID`` when it is a safe token (1-64 characters of letters, digits and
``._-``), else a new random one; it is answered in the ``X-Request-ID`` header and written, with
the method, the route's path template, the status and the duration, as one JSON object per line
on the logger ``ident_service.requests`` (:class:`JsonFormatter`, installed by
:func:`install_json_logging`). Nothing of the request's body, query or headers is logged (keys
stay out of the logs).
"""

from __future__ import annotations

import json
import logging
import re
import time
import uuid
from datetime import UTC, datetime

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ident_service.metrics import route_template

REQUEST_ID_HEADER = "x-request-id"
_SAFE_ID = re.compile(r"[A-Za-z0-9._-]{1,64}")
LOGGER = "ident_service.requests"
log = logging.getLogger(LOGGER)


def request_id(scope: Scope) -> str:
    """The client's ``X-Request-ID`` when it is a safe token, else a new random id."""
    for key, value in scope.get("headers", ()):
        if key == REQUEST_ID_HEADER.encode():
            text = value.decode("latin-1")
            if _SAFE_ID.fullmatch(text):
                return text
            break
    return uuid.uuid4().hex


class JsonFormatter(logging.Formatter):
    """A log record as one JSON object: ``ts`` (UTC, ISO 8601), ``level``, ``logger``,
    ``message`` and the record's ``fields`` (a dict passed as ``extra={"fields": ...}``)."""

    def format(self, record: logging.LogRecord) -> str:
        entry = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        entry.update(getattr(record, "fields", None) or {})
        if record.exc_info:
            entry["exception"] = self.formatException(record.exc_info)
        return json.dumps(entry, default=str)


def install_json_logging(level: int = logging.INFO) -> None:
    """Write :data:`LOGGER`'s records (and the service's job lines) as JSON lines on stderr,
    once per process."""
    for name in (LOGGER, "ident_service.jobs.events"):
        logger = logging.getLogger(name)
        if any(isinstance(h.formatter, JsonFormatter) for h in logger.handlers):
            continue
        handler = logging.StreamHandler()
        handler.setFormatter(JsonFormatter())
        logger.addHandler(handler)
        logger.setLevel(level)
        logger.propagate = False


class RequestLogMiddleware:
    """Request ids in and out, and a JSON line per request (see the module docstring)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        rid = request_id(scope)
        scope.setdefault("state", {})["request_id"] = rid
        start = time.perf_counter()
        status = {"code": None}

        async def send_with_id(message: Message) -> None:
            kind = message["type"]
            if kind in ("http.response.start", "websocket.http.response.start"):
                status["code"] = message["status"]
                headers = [*message.get("headers", ()), (REQUEST_ID_HEADER.encode(), rid.encode())]
                message = {**message, "headers": headers}
            elif kind == "websocket.accept":
                status["code"] = 101
            elif kind == "websocket.close" and status["code"] is None:
                status["code"] = message.get("code", 1000)
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            log.info(
                "request",
                extra={
                    "fields": {
                        "request_id": rid,
                        "kind": scope["type"],
                        "method": scope.get("method", "WEBSOCKET"),
                        "route": route_template(scope),
                        "status": status["code"] if status["code"] is not None else 500,
                        "duration_ms": round((time.perf_counter() - start) * 1e3, 3),
                    }
                },
            )
