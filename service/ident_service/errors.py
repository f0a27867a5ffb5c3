"""Errors of the service and their mapping to HTTP responses.

Domain errors of the library (:class:`ident.errors.IdentError`) become 4xx responses with the
library's message; the service's own errors carry their status code; storage errors become
507 (disk full) or 503 (data directory not writable, database unavailable); anything else is a
500. The body is always ``{"detail": <message>, "error": <class>}``, the message cut to
``Limits.max_error_chars`` with server paths and secrets removed (:mod:`ident_service.redact`).
"""

from __future__ import annotations

import errno
import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from ident import errors as ie
from ident_service.middleware import INTERNAL_ERROR
from ident_service.redact import clean_message

log = logging.getLogger("service")


class ServiceError(Exception):
    """An error with an HTTP status, raised by the service itself; ``label`` is the ``error``
    of the body (default: the class name)."""

    status_code = 400
    label: str | None = None

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class NotFound(ServiceError):
    status_code = 404


class Conflict(ServiceError):
    status_code = 409


class PayloadTooLarge(ServiceError):
    status_code = 413


class UnsupportedMedia(ServiceError):
    status_code = 415


class BadRequest(ServiceError):
    """Invalid input found by the service (422), labelled ``ValidationError`` as the request
    validation's 422s, so a client sees one label for one status."""

    status_code = 422
    label = "ValidationError"


#: Library error class -> HTTP status; the first match in the MRO wins.
STATUS_OF: dict[type[ie.IdentError], int] = {
    ie.NotFittedError: 409,
    ie.IdentError: 422,
}


def status_of(exc: ie.IdentError) -> int:
    for cls in type(exc).__mro__:
        if cls in STATUS_OF:
            return STATUS_OF[cls]
    return 422


def error_body(exc: Exception, message: str | None = None, limit: int = 300) -> dict:
    text = message if message is not None else str(exc)
    label = (exc.label if isinstance(exc, ServiceError) else None) or type(exc).__name__
    return {"detail": clean_message(text, limit) or label, "error": label}


def storage_error(exc: Exception) -> tuple[int, str, str]:
    """Status, error class and message of a storage failure (``OSError``, database errors)."""
    code = getattr(exc, "errno", None)
    text = str(getattr(exc, "orig", exc)).lower()
    if code in (errno.ENOSPC, errno.EDQUOT) or "full" in text:
        return 507, "InsufficientStorage", "the server's storage is full; try again later"
    if code in (errno.EACCES, errno.EPERM, errno.EROFS) or "readonly" in text:
        return (
            503,
            "StorageUnavailable",
            "the server cannot write its data directory (read-only or no permission); "
            "try again later",
        )
    return 503, "StorageUnavailable", "the server's storage is unavailable; try again later"


def _limit(request: Request) -> int:
    settings = getattr(request.app.state, "settings", None)
    return settings.limits.max_error_chars if settings is not None else 300


def validation_message(errors: list[dict]) -> str:
    """One line per problem, ``body.rate: Input should be greater than 0``; inputs not echoed."""
    parts = []
    for err in errors[:10]:
        loc = ".".join(str(x) for x in err.get("loc", ()))
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    more = f" (and {len(errors) - 10} more)" if len(errors) > 10 else ""
    return "; ".join(parts) + more


def install_handlers(app: FastAPI) -> None:
    """Register the exception handlers on ``app``."""

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        # FastAPI's default echoes the input, which fails to encode when it holds NaN
        errors = [
            {
                "loc": [str(x) for x in e.get("loc", ())],
                "msg": str(e.get("msg", "")),
                "type": str(e.get("type", "")),
            }
            for e in exc.errors()
        ]
        detail = clean_message(validation_message(errors), _limit(_request))
        body = {"detail": detail, "error": "ValidationError", "errors": errors}
        return JSONResponse(body, status_code=422)

    @app.exception_handler(ServiceError)
    async def _service_error(request: Request, exc: ServiceError) -> JSONResponse:
        body = error_body(exc, exc.message, _limit(request))
        return JSONResponse(body, status_code=exc.status_code)

    @app.exception_handler(ie.IdentError)
    async def _ident_error(request: Request, exc: ie.IdentError) -> JSONResponse:
        return JSONResponse(error_body(exc, limit=_limit(request)), status_code=status_of(exc))

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        name = {
            400: "BadRequest",
            404: "NotFound",
            405: "MethodNotAllowed",
            413: "PayloadTooLarge",
            422: "ValidationError",
        }.get(exc.status_code, "HTTPError")
        body = {"detail": clean_message(str(exc.detail), _limit(request)), "error": name}
        return JSONResponse(body, status_code=exc.status_code, headers=exc.headers)

    async def _storage_error(request: Request, exc: Exception) -> JSONResponse:
        status, name, message = storage_error(exc)
        log.error("storage error on %s: %s", request.url.path, exc)
        return JSONResponse({"detail": message, "error": name}, status_code=status)

    app.add_exception_handler(OSError, _storage_error)
    app.add_exception_handler(OperationalError, _storage_error)

    @app.exception_handler(Exception)
    async def _internal_error(_request: Request, exc: Exception) -> JSONResponse:
        # an exception of an outer middleware; the routes' are InternalErrorMiddleware's
        log.error("internal error: %s", type(exc).__name__)
        return JSONResponse(INTERNAL_ERROR, status_code=500)
