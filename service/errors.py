"""Errors of the service and their mapping to HTTP responses.

Domain errors of the library (:class:`ident.errors.IdentError`) become 4xx responses with the
library's message; the service's own errors carry their status code. The body is always
``{"detail": <message>, "error": <exception class name>}``.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from ident import errors as ie

log = logging.getLogger("service")


class ServiceError(Exception):
    """An error with an HTTP status, raised by the service itself."""

    status_code = 400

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
    status_code = 422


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


def error_body(exc: Exception, message: str | None = None) -> dict:
    return {"detail": message if message is not None else str(exc), "error": type(exc).__name__}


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
        body = {"detail": validation_message(errors), "error": "ValidationError", "errors": errors}
        return JSONResponse(body, status_code=422)

    @app.exception_handler(ServiceError)
    async def _service_error(_request: Request, exc: ServiceError) -> JSONResponse:
        return JSONResponse(error_body(exc, exc.message), status_code=exc.status_code)

    @app.exception_handler(ie.IdentError)
    async def _ident_error(_request: Request, exc: ie.IdentError) -> JSONResponse:
        return JSONResponse(error_body(exc), status_code=status_of(exc))
