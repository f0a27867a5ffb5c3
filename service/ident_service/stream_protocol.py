"""The ``/stream/identify`` wire protocol: configuration, frames, close codes.

Row layout of a sample (JSON ``rows`` or a binary frame of little-endian float64):
``t, q_1..q_n, dq_1..dq_n, [ddq_1..ddq_n,] [tau_1..tau_n,] [w_1..w_k]`` with the wrench on
the robot's measured axes in the sensor frame (N, N·m); ``ddq`` only when the configuration
says ``"filter": "none"`` (accelerations streamed by the client), ``tau`` (N·m) for the torque
and combined models, the wrench for the wrench and combined models.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import ConfigDict, Field, field_validator

from ident.identification.words import STREAM_METHODS
from ident_service.schemas import LINK_PATTERN, RowOptions, SensorSpec, from_table

Array = NDArray[np.float64]
MAX_BATCH_ROWS = 100_000


class ProtocolError(Exception):
    """A message breaks the protocol: the socket closes with ``code`` and ``reason``."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


# websocket close codes (RFC 6455 and the application range 4000-4999)
CLOSE_NORMAL = 1000
CLOSE_UNSUPPORTED = 1003  # a frame type or message type the protocol does not take
CLOSE_INVALID = 1007  # malformed payload: not JSON, wrong row width, NaN
CLOSE_TOO_BIG = 1009
CLOSE_INTERNAL = 1011
CLOSE_TRY_AGAIN = 1013  # the server serves its most streams (IDENT_MAX_STREAMS): try later
CLOSE_BAD_CONFIG = 4400  # the configuration names an unknown robot, estimator or parameter
CLOSE_UNAUTHORIZED = 4401


class StreamConfig(RowOptions):
    """First message of a ``/stream/identify`` connection.

    Every option means what it means for ``POST /estimates`` and ``ident identify``, with the
    same name and default (the one table, :mod:`ident.identification.options`): ``method``,
    ``filter``, ``bias``, ``model``, ``static_threshold``, ``friction``, ``armature``,
    ``max_gap``, ``trim``; ``resample`` other than ``none`` is refused (4400): a stream takes
    its stamps as they come. The old key ``estimator`` is refused (4400) with a message
    naming ``method``.
    """

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={
            "examples": [
                {
                    "type": "config",
                    "robot": "planar3",
                    "method": "rls",
                    "options": {"forgetting": 1.0},
                    "filter": "first:31.4",
                    "known": {"my1": 0.0},
                    "report_every": 500,
                    "dt": 0.001,
                }
            ]
        },
    )

    type: Literal["config"] = "config"
    robot: str = Field(pattern=r"^[A-Za-z0-9_.-]{1,64}$")
    method: Literal[STREAM_METHODS] = from_table(
        "method",
        "ws",
        description="Recursive (rls, kalman, gradient) or accumulated batch least squares (ols, "
        "wls: the batch pipeline's estimate over all samples so far, in constant memory); the "
        "default is POST /estimates' and `ident identify --method`'s.",
    )
    options: dict[str, float | int | bool | str | list[float]] = from_table(
        "options", "ws", default_factory=dict
    )
    known: dict[str, float] | None = from_table("known", "ws")
    report_every: int = from_table("report_every", "ws", ge=1, le=10_000_000)
    dt: float | None = from_table("dt", "ws", gt=0, le=10.0)
    sensor: SensorSpec | None = Field(
        None, description="The sensor's pose (xyz, rpy or frame), sign and axes, as --sensor."
    )
    sensor_frame: str | None = Field(
        None,
        pattern=LINK_PATTERN,
        description="URDF link whose frame is the sensor frame (fixed to the robot's root).",
    )
    gravity: list[float] | None = Field(
        None, min_length=3, max_length=3, description="Gravity in the root frame, m/s²."
    )

    @field_validator("known")
    @classmethod
    def _finite(cls, value):
        if value is not None and any(not math.isfinite(v) for v in value.values()):
            raise ValueError("known parameter values must be finite")
        return value


def _too_many(n: int, max_rows: int) -> None:
    if n > max_rows:
        raise ProtocolError(
            CLOSE_TOO_BIG, f"at most {max_rows} rows per batch (IDENT_MAX_FRAME_ROWS), got {n}"
        )
    if n == 0:
        raise ProtocolError(CLOSE_INVALID, "a samples message must hold at least one row")


def decode_binary(data: bytes, width: int, max_rows: int = MAX_BATCH_ROWS) -> Array:
    """Rows from a binary frame of little-endian float64 values (row count checked first)."""
    if len(data) % (8 * width):
        raise ProtocolError(
            CLOSE_INVALID,
            f"a binary frame must hold whole rows of {width} float64 values ({8 * width} "
            f"bytes), got {len(data)} bytes",
        )
    _too_many(len(data) // (8 * width), max_rows)
    return np.frombuffer(data, dtype="<f8").reshape(-1, width).astype(np.float64)


def decode_json_rows(message: dict[str, Any], session) -> Array:
    """Rows from a JSON ``samples`` message: ``rows`` or the arrays ``t, q, dq, [ddq,] wrench``.

    The row count is checked (``session.max_rows``) before the lists become arrays.
    """
    max_rows = getattr(session, "max_rows", MAX_BATCH_ROWS)
    try:
        if "rows" in message:
            if isinstance(message["rows"], list):
                _too_many(len(message["rows"]), max_rows)
            return np.asarray(message["rows"], dtype=np.float64)
        if isinstance(message["t"], list):
            _too_many(len(message["t"]), max_rows)
        parts = [np.asarray(message["t"], dtype=np.float64)[:, None]]
        keys = ["q", "dq", *(["ddq"] if session.uses_ddq else []),
                *(["tau"] if session.uses_tau else []),
                *(["wrench"] if session.uses_wrench else [])]  # fmt: skip
        for key in keys:
            a = np.asarray(message[key], dtype=np.float64)
            if a.ndim == 1:
                a = a[:, None]
            parts.append(a)
        return np.hstack(parts)
    except KeyError as exc:
        raise ProtocolError(
            CLOSE_INVALID,
            f"a samples message needs 'rows' or t, q, dq, [tau,] wrench; missing {exc}",
        ) from None
    except (TypeError, ValueError, IndexError) as exc:
        raise ProtocolError(
            CLOSE_INVALID, f"samples must be arrays of numbers: {exc}"[:120]
        ) from None
