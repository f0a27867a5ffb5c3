"""``WS /stream/identify``: online identification from streamed samples.

Protocol
--------
1. The client sends a JSON configuration (:class:`ident_service.streaming.StreamConfig`: the
   options of ``POST /estimates`` under the same names and defaults, ``method`` among them;
   ``sensor``, ``sensor_frame`` and ``gravity`` as the CLI's mount options); the server
   answers ``{"type": "ready", "method", "columns": [...], "row_width": w, "names": [...]}``.
2. The client sends batches: JSON ``{"type": "samples", "rows": [[...], ...]}`` (or the
   arrays ``t, q, dq, wrench``), or binary frames of little-endian float64 rows of ``w``
   values. Every ``report_every`` samples the server sends
   ``{"type": "estimate", "values", "std", "prediction_error": {"rms", "last"}, ...}``.
3. ``{"type": "report"}`` asks for an estimate now; ``{"type": "end"}`` gets the final
   estimate and a normal close (1000).

A protocol error sends ``{"type": "error", "detail", "code"}`` and closes the socket with the
code: 1003 unsupported frame or message type, 1007 malformed payload (not JSON, wrong row
width, NaN, times not increasing), 1009 batch too large, 1013 the server serves its most
streams (``IDENT_MAX_STREAMS``; try again later), 4400 invalid configuration (a robot of more
joints than ``IDENT_MAX_STREAM_JOINTS`` among them: identify it with a job), 4401 missing API
key (when one is configured).

The identifiers of all streams run in at most :data:`FEEDERS` threads at a time (the
compiled kernels hold the interpreter lock: more threads would not run faster, and the event
loop would wait for each of them), each call about ``FEED_SLICE_SECONDS`` long.
"""

from __future__ import annotations

import logging

import anyio
import anyio.to_thread
import numpy as np
from fastapi import APIRouter, WebSocket
from numpy.typing import NDArray
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from ident.errors import IdentError
from ident_service import jsonsafe
from ident_service.deps import principal_of
from ident_service.errors import NotFound
from ident_service.mapping import mount_words, mounted
from ident_service.redact import clean_message
from ident_service.robots import get_robot
from ident_service.settings import Limits
from ident_service.streaming import (
    CLOSE_BAD_CONFIG,
    CLOSE_INTERNAL,
    CLOSE_INVALID,
    CLOSE_NORMAL,
    CLOSE_TOO_BIG,
    CLOSE_TRY_AGAIN,
    CLOSE_UNSUPPORTED,
    ProtocolError,
    StreamConfig,
    StreamSession,
    decode_binary,
    decode_json_rows,
)

Array = NDArray[np.float64]
router = APIRouter(tags=["stream"])
log = logging.getLogger("ident_service.stream")


def _json(text: str, limits: Limits) -> dict:
    """A JSON object from a text frame, size and nesting checked before decoding (thread)."""
    try:
        message = jsonsafe.loads(
            text,
            max_bytes=limits.max_text_frame_bytes,
            max_depth=limits.max_json_depth,
            max_members=limits.max_json_members,
        )
    except jsonsafe.JSONLimitError as exc:
        code = CLOSE_TOO_BIG if exc.kind == "size" else CLOSE_INVALID
        raise ProtocolError(code, f"text frames must be JSON objects: {exc}"[:120]) from None
    if not isinstance(message, dict):
        raise ProtocolError(CLOSE_INVALID, "a JSON message must be an object with a 'type'")
    return message


FEEDERS = 2
"""Threads that run the streams' identifiers at a time (all streams of the process)."""


def _feeders(websocket: WebSocket) -> anyio.CapacityLimiter:
    """The app's limiter of the identifier threads (made on first use, in the loop)."""
    state = websocket.app.state
    if getattr(state, "stream_feeders", None) is None:
        state.stream_feeders = anyio.CapacityLimiter(FEEDERS)
    return state.stream_feeders


async def _in_feeder(websocket: WebSocket, fn, *args):
    """``fn(*args)`` in one of the identifier threads."""
    return await anyio.to_thread.run_sync(fn, *args, limiter=_feeders(websocket))


def _configure(websocket: WebSocket, message: dict) -> StreamSession:
    if "estimator" in message:  # the key before the one contract (POST /estimates' word)
        raise ProtocolError(
            CLOSE_BAD_CONFIG,
            "invalid configuration: the key 'estimator' is now 'method' (as in POST /estimates "
            "and ident identify --method)",
        )
    try:
        config = StreamConfig.model_validate(message)
    except ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        where = ".".join(str(x) for x in first.get("loc", ()))
        raise ProtocolError(
            CLOSE_BAD_CONFIG, f"invalid configuration: {where}: {first.get('msg')}"[:120]
        ) from None
    try:
        # the robot must be one the key's principal sees (built-in, bundled, or its own)
        robot = get_robot(websocket.app.state.storage, config.robot, principal_of(websocket))
        robot = mounted(robot, mount_words(config.model_dump()))  # the sensor, gravity
        limits: Limits = websocket.app.state.settings.limits
        if robot.n_joints > limits.max_stream_joints:
            raise ProtocolError(
                CLOSE_BAD_CONFIG,
                f"robot {config.robot!r} has {robot.n_joints} joints, more than "
                f"{limits.max_stream_joints} (IDENT_MAX_STREAM_JOINTS); identify it with a "
                "job, POST /estimates",
            )
        return StreamSession(robot=robot, config=config, max_rows=limits.max_frame_rows)
    except (NotFound, IdentError) as exc:
        raise ProtocolError(CLOSE_BAD_CONFIG, str(exc)[:120]) from None


async def _close(websocket: WebSocket, code: int, reason: str) -> None:
    reason = clean_message(reason, 120)
    try:
        await websocket.send_json({"type": "error", "code": code, "detail": reason})
        await websocket.close(code=code, reason=reason[:120])
    except (WebSocketDisconnect, RuntimeError):
        pass


def _check_size(frame: dict, limits: Limits) -> None:
    """Refuse a frame over ``max_frame_bytes`` before anything decodes it (1009)."""
    text, data = frame.get("text"), frame.get("bytes")
    if data is not None:
        size, limit, name = len(data), limits.max_frame_bytes, "IDENT_MAX_FRAME_BYTES"
    else:  # characters: at least one byte each, so the check is never looser than in bytes
        size, limit, name = (
            len(text or ""),
            limits.max_text_frame_bytes,
            "IDENT_MAX_TEXT_FRAME_BYTES",
        )
    if size > limit:
        kind = "a binary" if data is not None else "a text"
        raise ProtocolError(
            CLOSE_TOO_BIG, f"{kind} frame may hold at most {limit} bytes ({name}), got {size}"
        )
    if not size:
        raise ProtocolError(CLOSE_INVALID, "empty frame: send JSON messages or binary rows")


def _rows_of(message: dict, session: StreamSession) -> Array:
    """The rows of a JSON ``samples`` message (worker thread); other types raise."""
    kind = message.get("type", "samples")
    if kind == "config":
        raise ProtocolError(
            CLOSE_UNSUPPORTED, "already configured; open a new connection to change it"
        )
    if kind != "samples":
        raise ProtocolError(CLOSE_UNSUPPORTED, f"unknown message type {str(kind)[:40]!r}")
    return decode_json_rows(message, session)


def _feed(session: StreamSession, rows: Array) -> dict | None:
    """Check and feed one batch (worker thread); the estimate message when one is due."""
    session.check_rows(rows)
    try:
        return session.process(rows)
    except IdentError as exc:
        raise ProtocolError(CLOSE_INVALID, str(exc)[:120]) from None
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        log.warning("stream batch refused: %s: %s", type(exc).__name__, exc)
        raise ProtocolError(
            CLOSE_INVALID, f"the samples could not be processed: {exc}"[:120]
        ) from None


async def _on_frame(websocket: WebSocket, session: StreamSession, frame: dict) -> bool:
    """Handle one frame after the configuration; False once the stream has ended."""
    limits: Limits = websocket.app.state.settings.limits
    if frame.get("bytes") is not None:
        rows = await run_in_threadpool(
            decode_binary, frame["bytes"], session.width, session.max_rows
        )
    else:
        message = await run_in_threadpool(_json, frame["text"], limits)
        kind = message.get("type", "samples")
        if kind in ("report", "end"):
            await websocket.send_json(await _in_feeder(websocket, session.report))
            if kind == "end":
                await websocket.close(code=CLOSE_NORMAL)
            return kind != "end"
        rows = await run_in_threadpool(_rows_of, message, session)
    reply = await _in_feeder(websocket, _feed, session, rows)
    if reply is not None:
        await websocket.send_json(reply)
    return True


@router.websocket("/stream/identify")
async def stream_identify(websocket: WebSocket) -> None:
    limits: Limits = websocket.app.state.settings.limits
    await websocket.accept()
    streams: set = websocket.app.state.streams
    if len(streams) >= limits.max_streams:
        await _close(
            websocket,
            CLOSE_TRY_AGAIN,
            f"the server serves {len(streams)} streams, its most (IDENT_MAX_STREAMS); "
            "try again later",
        )
        return
    streams.add(websocket)  # closed with 1001 at a shutdown (ident_service.server)
    session: StreamSession | None = None
    try:
        while True:
            frame = await websocket.receive()
            if frame["type"] == "websocket.disconnect":
                return
            _check_size(frame, limits)
            if session is not None:
                if not await _on_frame(websocket, session, frame):
                    return
                continue
            if frame.get("text") is None:
                raise ProtocolError(
                    CLOSE_UNSUPPORTED, "the first message must be the JSON configuration"
                )
            message = await run_in_threadpool(_json, frame["text"], limits)
            session = await _in_feeder(websocket, _configure, websocket, message)
            await websocket.send_json(session.ready_message())
    except ProtocolError as exc:
        await _close(websocket, exc.code, exc.reason)
    except WebSocketDisconnect:
        return
    except Exception:  # never leave a socket hanging on a bug
        log.exception("stream failed")
        await _close(websocket, CLOSE_INTERNAL, "internal error")
    finally:
        streams.discard(websocket)
