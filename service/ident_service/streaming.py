"""One websocket connection's identification: the wire around a :class:`StreamIdentifier`.

A :class:`StreamSession` holds what one connection needs between batches: the
:class:`~ident.identification.streaming.StreamIdentifier` (rows, estimator, prediction
errors: the identification layer's), the row layout of the wire, and when the next report is
due. It validates and splits the batches and writes the messages; the numerics are the
identifier's. The wire format is in :mod:`ident_service.stream_protocol`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ident.robot import Robot
from ident_service.stream_protocol import (
    CLOSE_BAD_CONFIG,
    CLOSE_INTERNAL,
    CLOSE_INVALID,
    CLOSE_NORMAL,
    CLOSE_TOO_BIG,
    CLOSE_TRY_AGAIN,
    CLOSE_UNAUTHORIZED,
    CLOSE_UNSUPPORTED,
    MAX_BATCH_ROWS,
    ProtocolError,
    StreamConfig,
    decode_binary,
    decode_json_rows,
)

if TYPE_CHECKING:
    from ident.identification.streaming import StreamIdentifier

Array = NDArray[np.float64]
FEED_SLICE_ROWS = 8192
"""Most rows fed to the identifier per call; a larger frame is fed in slices."""
FEED_SLICE_SECONDS = 0.02
"""Time one call of the identifier should take, s: the compiled kernels hold the interpreter
lock, so this is about how long the event loop can wait for a stream."""
ROW_SECONDS_PER_PARAMETER = (0.29e-6, 1.5e-9)
"""``(a, b)``: one row costs about ``a * p + b * p**2`` s for a model of ``p`` parameters
(recursive least squares, measured on a 2-core x86_64: the Panda's 48 parameters 17.5 us, a
64-joint chain's 321 parameters 251 us)."""


def slice_rows(parameters: int) -> int:
    """Rows of one identifier call for a model of ``parameters`` parameters: about
    :data:`FEED_SLICE_SECONDS`, at most :data:`FEED_SLICE_ROWS` (a 3-joint arm: 8192, the
    Panda: 1151, a 64-joint chain: 80). By the model alone, not by measured time, so that a
    stream's slices, and the round-off of its estimate, are the same on every run."""
    a, b = ROW_SECONDS_PER_PARAMETER
    per_row = a * parameters + b * parameters**2
    return int(min(max(FEED_SLICE_SECONDS / per_row, 1), FEED_SLICE_ROWS))


__all__ = [
    "CLOSE_BAD_CONFIG",
    "CLOSE_INTERNAL",
    "CLOSE_INVALID",
    "CLOSE_NORMAL",
    "CLOSE_TOO_BIG",
    "CLOSE_TRY_AGAIN",
    "CLOSE_UNAUTHORIZED",
    "CLOSE_UNSUPPORTED",
    "MAX_BATCH_ROWS",
    "ProtocolError",
    "StreamConfig",
    "StreamSession",
    "decode_binary",
    "decode_json_rows",
]


@dataclass
class StreamSession:
    """State of one streaming identification.

    Parameters
    ----------
    robot : Robot
    config : StreamConfig
    max_rows : int
        Most rows of one batch (``Limits.max_frame_rows``).
    """

    robot: Robot
    config: StreamConfig
    max_rows: int = MAX_BATCH_ROWS
    identifier: StreamIdentifier = field(init=False)
    since_report: int = field(init=False, default=0)
    slice_rows: int = field(init=False)

    def __post_init__(self) -> None:
        from ident.identification.streaming import StreamIdentifier  # the estimators: cvxpy

        cfg = self.config
        self.identifier = StreamIdentifier(
            self.robot,
            method=cfg.method,
            options=cfg.options,
            filter=cfg.filter,
            known=cfg.known,
            bias=cfg.bias,
            dt=cfg.dt,
            model=cfg.model,
            friction=cfg.friction,
            armature=cfg.armature,
            resample=cfg.resample,
            max_gap=cfg.max_gap,
            static_threshold=cfg.static_threshold,
            trim=cfg.trim,
        )  # unknown options, filters, parameters, row words fail here, at configuration time
        self.slice_rows = slice_rows(len(self.identifier.names))

    # -- layout --------------------------------------------------------------------------------
    @property
    def uses_ddq(self) -> bool:
        return self.identifier.uses_accelerations

    @property
    def uses_tau(self) -> bool:
        """Whether every sample carries the joint torques (torque and combined models)."""
        return self.identifier.spec.has_torque

    @property
    def uses_wrench(self) -> bool:
        """Whether every sample carries the base wrench (wrench, combined, gravity models)."""
        return self.identifier.spec.has_wrench

    @property
    def axes(self) -> list[str]:
        """The measured axes in the rows (none for the torque model)."""
        return list(self.robot.sensor.axes) if self.uses_wrench else []

    @property
    def columns(self) -> list[str]:
        names = self.robot.joint_names
        cols = ["t", *(f"q_{j}" for j in names), *(f"dq_{j}" for j in names)]
        if self.uses_ddq:
            cols += [f"ddq_{j}" for j in names]
        if self.uses_tau:
            cols += [f"tau_{j}" for j in names]
        return cols + self.axes

    @property
    def width(self) -> int:
        return len(self.columns)

    @property
    def names(self) -> list[str]:
        return list(self.identifier.names)

    @property
    def expressions(self) -> list[str]:
        return list(self.identifier.expressions)

    def ready_message(self) -> dict[str, Any]:
        return {
            "type": "ready",
            "robot": self.robot.name,
            "method": self.config.method,
            "columns": self.columns,
            "row_width": self.width,
            "binary": "little-endian float64 rows of row_width values",
            "names": self.names,
            "expressions": self.expressions,
            "axes": self.axes,
            "groups": list(self.identifier.groups),
            "model": self.config.model,
            "report_every": self.config.report_every,
        }

    # -- data ----------------------------------------------------------------------------------
    def check_rows(self, rows: Array) -> Array:
        """Validate a batch (M, width); :class:`ProtocolError` with the first bad cell."""
        if rows.ndim != 2 or rows.shape[1] != self.width:
            raise ProtocolError(
                CLOSE_INVALID,
                f"rows must have {self.width} values ({','.join(self.columns[:4])},...), "
                f"got shape {rows.shape}",
            )
        if rows.shape[0] > self.max_rows:
            raise ProtocolError(
                CLOSE_TOO_BIG, f"at most {self.max_rows} rows per batch, got {rows.shape[0]}"
            )
        if rows.shape[0] == 0:
            raise ProtocolError(CLOSE_INVALID, "a samples message must hold at least one row")
        bad = np.argwhere(~np.isfinite(rows))
        if bad.size:
            i, j = bad[0]
            raise ProtocolError(
                CLOSE_INVALID,
                f"row {i} column {self.columns[j]} is {rows[i, j]}; samples must be finite",
            )
        t = rows[:, 0]
        if t[0] <= self.identifier.last_t or np.any(np.diff(t) <= 0):
            raise ProtocolError(
                CLOSE_INVALID, "sample times must be strictly increasing across batches"
            )
        return rows

    def process(self, rows: Array) -> dict[str, Any] | None:
        """Feed one validated batch; returns an estimate message when one is due.

        Raises
        ------
        IdentError
            When the identifier refuses the batch (e.g. one sample and no ``dt`` yet).
        """
        _one_kernel_thread()
        if rows.shape[0] == 0:
            return None
        n = self.robot.n_joints
        at = 1 + (3 if self.uses_ddq else 2) * n  # where tau, then the wrench, start
        after = at + (n if self.uses_tau else 0)
        # in slices of about FEED_SLICE_SECONDS (slice_rows): the compiled kernels hold the
        # GIL, and the event loop must get it back between them (a 100 000-row frame in one
        # call stalled /health for 0.6 s; 8192 rows of a 256-joint chain took minutes)
        self.identifier.infer_dt(rows[:FEED_SLICE_ROWS, 0])  # as from one call, whatever the slices
        start = 0
        while start < rows.shape[0]:
            part = rows[start : start + self.slice_rows]
            start += part.shape[0]
            self.identifier.feed(
                part[:, 0],
                part[:, 1 : 1 + n],
                part[:, 1 + n : 1 + 2 * n],
                part[:, after:] if self.uses_wrench else None,
                ddq=part[:, 1 + 2 * n : 1 + 3 * n] if self.uses_ddq else None,
                tau=part[:, at:after] if self.uses_tau else None,
            )
        self.since_report += rows.shape[0]
        if self.since_report >= self.config.report_every:
            return self.report()
        return None

    def report(self) -> dict[str, Any]:
        """The estimate message: values, std and the prediction error since the last report."""
        self.since_report = 0
        report = self.identifier.report()
        message: dict[str, Any] = {
            "type": "estimate",
            "n_samples": report.n_samples,
            "t": report.t,
        }
        if report.values is None:
            return {
                **message,
                "names": self.names,
                "values": None,
                "std": None,
                "prediction_error": None,
                "note": (report.note or "")[:300],
            }
        error = report.error
        return {
            **message,
            "warnings": [w[:500] for w in report.warnings],
            "names": self.names,
            "values": _clean(report.values),
            "std": None if report.std is None else _clean(report.std),
            "prediction_error": {
                "axes": self.axes,
                "groups": list(self.identifier.groups),
                "rms": _clean(error.rms),
                "last": _clean(error.last),
                "n_samples": error.n_samples,
                "rms_total": _clean(error.rms_total),
            },
        }


def _one_kernel_thread() -> None:
    """Run the library's parallel numba kernels on one thread in this (worker) thread.

    A streamed batch is small (tens to hundreds of samples): launching the kernels' thread team
    costs far more than the work (measured: 11 ms per call on 2 busy cores against 0.07 ms on
    one thread for 100 planar3 samples), and several connections already run side by side.
    ``numba.set_num_threads`` is thread-local, so the worker processes of batch jobs keep
    their parallel kernels.
    """
    import numba

    if numba.get_num_threads() != 1:
        numba.set_num_threads(1)


def _clean(values: Array) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float).ravel()]
