"""The interactive API documentation at ``/docs``, served with its assets (works offline).

FastAPI's default ``/docs`` page loads Swagger UI from a CDN, so it is blank on a machine
without internet access. Here the page is FastAPI's own (:func:`get_swagger_ui_html`) pointed at
the Swagger UI files of the ``swagger-ui-bundle`` package (Apache-2.0), mounted at
:data:`ASSETS_PATH`. ReDoc, which has no bundled copy, is not offered.
"""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.responses import HTMLResponse
from starlette.staticfiles import StaticFiles

DOCS_PATH = "/docs"
ASSETS_PATH = "/docs-assets"
OAUTH2_REDIRECT_PATH = "/docs/oauth2-redirect"
#: the paths of the documentation (``IDENT_PUBLIC_DOCS`` opens them, and the assets' folder)
DOCS_PATHS = (DOCS_PATH, OAUTH2_REDIRECT_PATH, "/openapi.json")


def install_docs(app: FastAPI) -> None:
    """Add ``/docs``, its OAuth2 redirect page and the Swagger UI assets to ``app``."""
    import swagger_ui_bundle

    app.mount(
        ASSETS_PATH, StaticFiles(directory=swagger_ui_bundle.swagger_ui_path), name="docs-assets"
    )

    @app.get(DOCS_PATH, include_in_schema=False)
    async def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} - API documentation",
            oauth2_redirect_url=OAUTH2_REDIRECT_PATH,
            swagger_js_url=f"{ASSETS_PATH}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_PATH}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS_PATH}/favicon-32x32.png",
        )

    @app.get(OAUTH2_REDIRECT_PATH, include_in_schema=False)
    async def swagger_ui_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()
