"""``ident serve``: run the HTTP service (uvicorn) on a data directory."""

from __future__ import annotations

from pathlib import Path

import typer

from ident.cli.app import app
from ident.errors import InputError


@app.command()
def serve(
    host: str = typer.Option(
        "127.0.0.1", envvar="IDENT_HOST", help="Interface to listen on (0.0.0.0 for all)."
    ),
    port: int = typer.Option(8000, min=1, max=65535, envvar="IDENT_PORT", help="TCP port."),
    data_dir: Path | None = typer.Option(
        None,
        "--data-dir",
        readable=False,
        help="Stored files and database (default: $IDENT_DATA_DIR or ./ident-data).",
    ),
    workers: int | None = typer.Option(
        None, min=1, help="Estimation worker processes ($IDENT_WORKERS)."
    ),
    log_level: str = typer.Option("info", help="uvicorn log level."),
) -> None:
    """Serve the REST API and the streaming websocket.

    Settings come from the environment (IDENT_HOST, IDENT_PORT, IDENT_DATA_DIR,
    IDENT_DATABASE_URL, IDENT_API_KEY, IDENT_PUBLIC_HEALTH, IDENT_PUBLIC_DOCS,
    IDENT_CORS_ORIGINS, IDENT_MAX_UPLOAD_MB, IDENT_WORKERS, IDENT_HEADER_TIMEOUT_S,
    IDENT_BODY_TIMEOUT_S, IDENT_SHUTDOWN_TIMEOUT_S); the options here override them.
    """
    # The service and its web stack are imported only here: the library never depends on them.
    from pydantic import ValidationError

    from ident_service.app import create_app
    from ident_service.server import serve as serve_app
    from ident_service.settings import Settings

    overrides = {}
    if data_dir is not None:
        overrides["data_dir"] = data_dir
    if workers is not None:
        overrides["workers"] = workers
    try:
        settings = Settings(**overrides)
    except ValidationError as exc:  # a bad IDENT_* variable: say which, in one line
        problems = "; ".join(
            f"{'.'.join(str(x) for x in e['loc'])}: {e['msg']}" for e in exc.errors()
        )
        raise InputError(f"invalid service settings: {problems}") from None
    if settings.data_dir.exists() and not settings.data_dir.is_dir():
        raise InputError(f"--data-dir {settings.data_dir}: not a directory")
    settings.data_dir.mkdir(parents=True, exist_ok=True)  # an OSError here is one error line
    serve_app(
        create_app(settings),
        shutdown_timeout_s=settings.shutdown_timeout_s,
        header_timeout_s=settings.header_timeout_s,
        body_timeout_s=settings.body_timeout_s,
        host=host,
        port=port,
        log_level=log_level,
        # bigger frames are refused (1009) before they are decoded
        ws_max_size=max(settings.limits.max_frame_bytes, settings.limits.max_text_frame_bytes),
        # no permessage-deflate: its zlib runs on the event loop (8 MiB frames from six
        # streams held /health for 1 s) and the samples, floats, hardly compress
        ws_per_message_deflate=False,
    )
