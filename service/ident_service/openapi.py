"""The OpenAPI document as the service answers: every error in the one error format.

FastAPI documents its own validation answer (``HTTPValidationError``) for 422; the service
answers every error with :class:`ident_service.schemas.Error` instead, so the document says that,
and
it lists the statuses any operation may answer (400, 401 with a key, 413, 500, 503, 507).
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi

from ident_service.schemas import Error

ERROR_REF = {"$ref": "#/components/schemas/Error"}

#: Statuses every operation may answer, in the error format.
COMMON_ERRORS: dict[int | str, dict[str, Any]] = {
    400: {"model": Error, "description": "Malformed request body (e.g. broken multipart)."},
    401: {"model": Error, "description": "Missing or wrong X-API-Key (when a key is configured)."},
    413: {"model": Error, "description": "Request body over a limit (IDENT_MAX_*)."},
    500: {"model": Error, "description": "Internal error; the server log has the details."},
    503: {"model": Error, "description": "Storage unavailable (data directory not writable)."},
    507: {"model": Error, "description": "Storage full."},
}


def install_openapi(app: FastAPI) -> None:
    """Make ``app.openapi()`` document the service's own error answers."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(
            title=app.title,
            version=app.version,
            description=app.description,
            routes=app.routes,
        )
        for operations in schema.get("paths", {}).values():
            for operation in operations.values():
                responses = operation.get("responses", {})
                if "422" in responses:
                    responses["422"] = {
                        "description": "Invalid input.",
                        "content": {"application/json": {"schema": ERROR_REF}},
                    }
        components = schema.get("components", {}).get("schemas", {})
        components.pop("HTTPValidationError", None)
        components.pop("ValidationError", None)
        app.openapi_schema = schema
        return schema

    app.openapi = openapi
