"""The FastAPI application factory.

Examples
--------
>>> from ident_service.app import create_app
>>> from ident_service.settings import Settings
>>> app = create_app(Settings(data_dir="ident-data"))  # doctest: +SKIP
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI
from starlette.middleware.cors import CORSMiddleware

import ident
from ident_service.cluster import make_runner
from ident_service.deps import ApiKeyDep, no_unknown_query
from ident_service.docs import ASSETS_PATH, DOCS_PATHS, install_docs
from ident_service.errors import install_handlers
from ident_service.metrics import MetricsMiddleware, ServiceMetrics
from ident_service.metrics import router as metrics_router
from ident_service.middleware import (
    ApiKeyMiddleware,
    BodySizeLimitMiddleware,
    InternalErrorMiddleware,
)
from ident_service.openapi import COMMON_ERRORS, install_openapi
from ident_service.owner import this_process
from ident_service.redact import install_log_redaction
from ident_service.requestlog import RequestLogMiddleware, install_json_logging
from ident_service.routers import estimates, feedforward, health, logs, predict, robots, stream, web
from ident_service.settings import Settings, get_settings
from ident_service.storage import Storage

log = logging.getLogger("service")

DESCRIPTION = """
Identify the inertial parameters of fixed-base robots from the base reaction wrench.

Upload logs (CSV or ROS 2 MCAP), start estimation jobs, fetch the estimates and PD+
feedforward tables, or stream samples over the websocket `/stream/identify` and watch the
parameters converge. When the service has an API key, send it as `X-API-Key` everywhere
(websocket clients that cannot set headers may add `?api_key=`).

**Websocket `/stream/identify`.** First message, JSON:
`{"type": "config", "robot": "planar3", "method": "rls", "options": {"noise_var": 1e-4},
"filter": "first:31.4", "known": {}, "report_every": 500}` (methods `rls`, `kalman`,
`gradient`, or `ols`/`wls` accumulated in constant memory, default `wls` as for
`POST /estimates`; the old key `estimator` closes with 4400; `filter: "none"` streams
accelerations instead; `sensor`, `sensor_frame` and `gravity` as the CLI's `--sensor`,
`--sensor-frame`, `--gravity`).
The server answers `{"type": "ready", "columns": [...], "row_width": w}`.
Then send binary frames of little-endian float64 rows `t, q..., dq..., [ddq...,] wrench...`
(the robot's measured axes, sensor frame) or JSON `{"type": "samples", "rows": [[...]]}`;
every `report_every` samples comes `{"type": "estimate", "values", "std", "prediction_error"}`.
`{"type": "report"}` asks now, `{"type": "end"}` gets the final estimate and closes (1000).
Errors send `{"type": "error", "code", "detail"}` and close: 1003 unsupported frame or message,
1007 malformed payload (not JSON, wrong width, NaN, time not increasing), 1009 batch too large,
4400 invalid configuration, 4401 missing key.
"""


def create_app(settings: Settings | None = None) -> FastAPI:
    """A new application for ``settings`` (default: :func:`get_settings`).

    Storage and the worker pool are opened in the lifespan (start-up) and closed at shutdown;
    jobs left queued or running by a previous process are marked ``interrupted``.
    """
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        install_log_redaction()  # after the server configured its loggers
        install_json_logging()
        owner = this_process().id
        storage = Storage(settings.data_dir, settings.resolved_database_url, owner=owner)
        storage.blobs.clean_tmp()
        previous_tempdir = tempfile.tempdir
        if getattr(app.state, "owns_process", False):  # ident serve (ident_service.server)
            # a request's temporary files (a zipped bag extracted while it is read) under the
            # data folder: a crash leaves them where the next start-up removes them
            tempfile.tempdir = str(storage.blobs.tmp)
            # CSV uploads parsed by pandas: the readers take it once it is imported (numpy's
            # loadtxt, 4x slower per byte, is for one-shot commands that skip pandas' import)
            import pandas  # noqa: F401
        interrupted = storage.interrupt_orphans(settings.stale_after_s)
        if interrupted:
            log.warning(
                "marked %d unfinished jobs of stopped processes as interrupted: %s",
                len(interrupted),
                interrupted,
            )
        app.state.storage = storage
        app.state.runner = make_runner(storage, settings)
        try:
            yield
        finally:
            app.state.runner.shutdown()
            storage.close()
            tempfile.tempdir = previous_tempdir

    app = FastAPI(
        title="ident",
        version=ident.__version__,
        description=DESCRIPTION,
        lifespan=lifespan,
        responses=COMMON_ERRORS,
        dependencies=[Depends(no_unknown_query)],
        docs_url=None,  # ident_service.docs: Swagger UI from bundled assets, no CDN
        redoc_url=None,
    )
    app.state.settings = settings
    app.dependency_overrides[get_settings] = lambda: settings
    install_handlers(app)
    install_openapi(app)
    install_docs(app)
    app.state.streams = set()  # the open websockets (ident_service.server closes them: 1001)
    app.state.metrics = ServiceMetrics()
    app.state.metrics.watch_jobs(lambda: app.state.runner.counts())
    app.include_router(metrics_router, dependencies=[ApiKeyDep])
    app.include_router(health.router, dependencies=[] if settings.public_health else [ApiKeyDep])
    for module in (robots, logs, estimates, feedforward, predict, web):
        app.include_router(module.router)
    app.include_router(stream.router)
    app.add_middleware(InternalErrorMiddleware)  # innermost: a route's error keeps the connection
    app.add_middleware(
        BodySizeLimitMiddleware,
        limit=settings.max_upload_bytes,
        json_limit=settings.limits.max_json_body_bytes,
    )
    keyring = settings.keyring  # IDENT_API_KEY, IDENT_API_KEYS_FILE, IDENT_API_KEYS
    if keyring is not None:
        public = {"/health", "/health/live"} if settings.public_health else set()
        public |= set(web.PUBLIC_PATHS)  # the web page: no data, the key is typed there
        if settings.public_docs:
            public |= set(DOCS_PATHS)
        docs_prefixes = (ASSETS_PATH + "/",) if settings.public_docs else ()
        app.add_middleware(
            ApiKeyMiddleware,
            keyring=keyring,
            public=frozenset(public),
            public_prefixes=(*web.PUBLIC_PREFIXES, *docs_prefixes),
        )
    app.add_middleware(MetricsMiddleware, metrics=app.state.metrics)  # 401s counted too
    app.add_middleware(RequestLogMiddleware)
    if settings.cors_origins:  # outermost: a preflight is answered before the key is asked
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["*"],
            allow_headers=["*"],
            expose_headers=["Location"],
        )
    return app
