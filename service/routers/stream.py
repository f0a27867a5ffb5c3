"""``WS /stream/identify``: online identification from streamed samples.

Protocol
--------
1. The client sends a JSON configuration (:class:`service.streaming.StreamConfig`; with
   ``sensor``, ``sensor_frame`` and ``gravity`` as the CLI's mount options); the server
   answers ``{"type": "ready", "columns": [...], "row_width": w, "names": [...]}``.
2. The client sends batches: JSON ``{"type": "samples", "rows": [[...], ...]}`` (or the
   arrays ``t, q, dq, wrench``), or binary frames of little-endian float64 rows of ``w``
   values. Every ``report_every`` samples the server sends
   ``{"type": "estimate", "values", "std", "prediction_error": {"rms", "last"}, ...}``.
3. ``{"type": "report"}`` asks for an estimate now; ``{"type": "end"}`` gets the final
   estimate and a normal close (1000).

A protocol error sends ``{"type": "error", "detail", "code"}`` and closes the socket with the
code: 1003 unsupported frame or message type, 1007 malformed payload (not JSON, wrong row
width, NaN, times not increasing), 1009 batch too large, 4400 invalid configuration,
4401 missing API key (when one is configured).
"""

from __future__ import annotations

import json
import logging

from fastapi import APIRouter, WebSocket
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from ident.errors import IdentError
from service.errors import NotFound
from service.mapping import mount_words, mounted
from service.robots import get_robot
from service.streaming import (
    CLOSE_BAD_CONFIG,
    CLOSE_INTERNAL,
    CLOSE_INVALID,
    CLOSE_NORMAL,
    CLOSE_UNSUPPORTED,
    ProtocolError,
    StreamConfig,
    StreamSession,
    decode_binary,
    decode_json_rows,
)

router = APIRouter(tags=["stream"])
log = logging.getLogger("service.stream")


def _json(text: str) -> dict:
    try:
        message = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProtocolError(CLOSE_INVALID, f"text frames must be JSON: {exc}"[:120]) from None
    if not isinstance(message, dict):
        raise ProtocolError(CLOSE_INVALID, "a JSON message must be an object with a 'type'")
    return message


def _configure(websocket: WebSocket, message: dict) -> StreamSession:
    try:
        config = StreamConfig.model_validate(message)
    except ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        where = ".".join(str(x) for x in first.get("loc", ()))
        raise ProtocolError(
            CLOSE_BAD_CONFIG, f"invalid configuration: {where}: {first.get('msg')}"[:120]
        ) from None
    try:
        robot = get_robot(websocket.app.state.storage, config.robot)
        robot = mounted(robot, mount_words(config.model_dump()))  # the sensor, gravity
        return StreamSession(robot=robot, config=config)
    except (NotFound, IdentError) as exc:
        raise ProtocolError(CLOSE_BAD_CONFIG, str(exc)[:120]) from None


async def _close(websocket: WebSocket, code: int, reason: str) -> None:
    try:
        await websocket.send_json({"type": "error", "code": code, "detail": reason})
        await websocket.close(code=code, reason=reason[:120])
    except (WebSocketDisconnect, RuntimeError):
        pass


@router.websocket("/stream/identify")
async def stream_identify(websocket: WebSocket) -> None:
    await websocket.accept()
    session: StreamSession | None = None
    try:
        while True:
            frame = await websocket.receive()
            if frame["type"] == "websocket.disconnect":
                return
            text, data = frame.get("text"), frame.get("bytes")
            if session is None:
                if text is None:
                    raise ProtocolError(
                        CLOSE_UNSUPPORTED, "the first message must be the JSON configuration"
                    )
                session = await run_in_threadpool(_configure, websocket, _json(text))
                await websocket.send_json(session.ready_message())
                continue
            if data is not None:
                rows = decode_binary(data, session.width)
            else:
                message = _json(text)
                kind = message.get("type", "samples")
                if kind == "report":
                    await websocket.send_json(session.report())
                    continue
                if kind == "end":
                    await websocket.send_json(session.report())
                    await websocket.close(code=CLOSE_NORMAL)
                    return
                if kind == "config":
                    raise ProtocolError(
                        CLOSE_UNSUPPORTED, "already configured; open a new connection to change it"
                    )
                if kind != "samples":
                    raise ProtocolError(CLOSE_UNSUPPORTED, f"unknown message type {kind!r}")
                rows = decode_json_rows(message, session)
            session.check_rows(rows)
            try:
                reply = await run_in_threadpool(session.process, rows)
            except IdentError as exc:
                raise ProtocolError(CLOSE_INVALID, str(exc)[:120]) from None
            if reply is not None:
                await websocket.send_json(reply)
    except ProtocolError as exc:
        await _close(websocket, exc.code, exc.reason)
    except WebSocketDisconnect:
        return
    except Exception:  # never leave a socket hanging on a bug
        log.exception("stream failed")
        await _close(websocket, CLOSE_INTERNAL, "internal error")
