"""Running the application under uvicorn with a bounded, graceful shutdown.

On SIGTERM or SIGINT :class:`GracefulServer` first closes every open streaming websocket with
1001 (going away) and a reason, so that clients know to reconnect elsewhere (uvicorn alone
closes them with 1012), then lets uvicorn stop: no new connections, requests in flight finish
within ``shutdown_timeout_s`` (uvicorn's ``timeout_graceful_shutdown``; then they are dropped),
and the lifespan's shutdown marks this process's unfinished jobs ``interrupted``. A second
signal stops at once.
"""

from __future__ import annotations

import asyncio
import logging
from types import FrameType
from typing import Any

import uvicorn
from fastapi import FastAPI

from ident_service.protocol import timed_protocol

log = logging.getLogger("ident_service.server")
GOING_AWAY = 1001
GOING_AWAY_REASON = "the server is shutting down; reconnect to another instance or later"
#: seconds the streams get to be closed before uvicorn's own shutdown starts
CLOSE_STREAMS_S = 5.0


async def close_streams(app: FastAPI) -> int:
    """Close every open streaming websocket of ``app`` with 1001; how many."""
    sockets = list(getattr(app.state, "streams", ()))
    for websocket in sockets:
        try:
            await websocket.close(code=GOING_AWAY, reason=GOING_AWAY_REASON)
        except Exception:  # already closing or gone: nothing to tell it
            log.debug("stream already closed", exc_info=True)
    return len(sockets)


class GracefulServer(uvicorn.Server):
    """uvicorn's server, closing the streams with 1001 before its own shutdown."""

    def __init__(self, config: uvicorn.Config, app: FastAPI) -> None:
        super().__init__(config)
        self.app = app
        self._closing: asyncio.Task | None = None

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        if self._closing is not None or self.should_exit:  # a second signal: at once
            super().handle_exit(sig, frame)
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:  # not inside the loop: nothing to close first
            super().handle_exit(sig, frame)
            return
        self._closing = loop.create_task(self._close_then_exit(sig, frame))

    async def _close_then_exit(self, sig: int, frame: FrameType | None) -> None:
        try:
            closed = await asyncio.wait_for(close_streams(self.app), CLOSE_STREAMS_S)
            if closed:
                log.info("closed %d streams (1001) for the shutdown", closed)
        except Exception:
            log.warning("closing the streams for the shutdown failed", exc_info=True)
        finally:
            super().handle_exit(sig, frame)


def serve(
    app: FastAPI,
    *,
    shutdown_timeout_s: float,
    header_timeout_s: float,
    body_timeout_s: float,
    **config: Any,
) -> None:
    """Run ``app`` with uvicorn's ``config`` (host, port, log_level, ...) until a signal.

    Requests are read by uvicorn's h11 protocol with the read deadlines of
    :mod:`ident_service.protocol` (s). The app owns the process: its temporary files go to its
    data folder (see :func:`ident_service.app.create_app`).
    """
    app.state.owns_process = True
    config = {
        "timeout_graceful_shutdown": shutdown_timeout_s,
        "http": timed_protocol(header_timeout_s, body_timeout_s),
        **config,
    }
    server = GracefulServer(uvicorn.Config(app, **config), app)
    server.run()
