"""Online identification for one websocket connection: library calls, with their state.

A :class:`StreamSession` holds what one connection needs between batches: the robot, the
pipeline's problem (:func:`ident.estimation.pipeline.make_problem`: wrench base parameters,
known parameters, bias columns), the causal filter state of the batch pipeline's rows
(:func:`ident.filtering.central_rows`, so a stream sees exactly the rows a batch
job sees, start-up transient trimmed alike) and an estimator of :mod:`ident.estimation`
fed with ``partial_fit``: recursive (RLS, Kalman, the paper's gradient law) or accumulated
batch least squares. It does no numerics of its own beyond arranging arrays. The wire
format is in :mod:`service.stream_protocol`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError, NotExcitedError, PoorExcitationWarning
from ident.robot import Robot
from service.stream_protocol import (
    CLOSE_BAD_CONFIG,
    CLOSE_INTERNAL,
    CLOSE_INVALID,
    CLOSE_NORMAL,
    CLOSE_TOO_BIG,
    CLOSE_UNAUTHORIZED,
    CLOSE_UNSUPPORTED,
    MAX_BATCH_ROWS,
    ProtocolError,
    StreamConfig,
    decode_binary,
    decode_json_rows,
)

Array = NDArray[np.float64]
__all__ = [
    "CLOSE_BAD_CONFIG",
    "CLOSE_INTERNAL",
    "CLOSE_INVALID",
    "CLOSE_NORMAL",
    "CLOSE_TOO_BIG",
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
    """

    robot: Robot
    config: StreamConfig
    bp: Any = field(init=False)
    problem: Any = field(init=False)
    estimator: Any = field(init=False)
    spec: Any = field(init=False, default=None)
    rowspec: Any = field(init=False, default=None)
    skip: int | None = field(init=False, default=None)
    filter_state: Any = field(init=False, default=None)
    dt: float | None = field(init=False, default=None)
    n_samples: int = field(init=False, default=0)
    fitted: bool = field(init=False, default=False)
    last_coef: Array | None = field(init=False, default=None)
    since_report: int = field(init=False, default=0)
    last_t: float = field(init=False, default=-math.inf)
    err_sq: Array = field(init=False)
    err_count: int = field(init=False, default=0)
    last_error: Array = field(init=False)

    def __post_init__(self) -> None:
        from ident.estimation.pipeline import make_problem
        from ident.estimation.rows import DEFAULT_FILTER, RowSpec

        cfg = self.config
        if cfg.filter == "none":
            self.rowspec = RowSpec(form="accel", bias=cfg.bias)
        else:
            self.rowspec = RowSpec(
                form="filtered", filter=cfg.filter or DEFAULT_FILTER, bias=cfg.bias
            )
        self.problem = make_problem(self.robot, self.rowspec, cfg.known)
        self.bp = self.problem.base
        self.spec = None if self.rowspec.form == "accel" else self.rowspec.spec
        self.dt = cfg.dt
        self.skip = None if self.dt is None else self.rowspec.trim_samples(self.dt)
        self.estimator = None
        self._new_estimator()  # unknown options fail here, at configuration time
        k = len(self.robot.sensor.axes)
        self.err_sq = np.zeros(k)
        self.last_error = np.zeros(k)

    @property
    def recursive(self) -> bool:
        return self.config.estimator in ("rls", "kalman", "gradient")

    def _estimator_class(self):
        from ident.estimation import recursive
        from ident.estimation.lstsq import LeastSquares

        return {
            "rls": recursive.RecursiveLeastSquares,
            "kalman": recursive.KalmanFilter,
            "gradient": recursive.GradientEstimator,
            "ols": LeastSquares,
            "wls": LeastSquares,
        }[self.config.estimator]

    def _new_estimator(self):
        """An estimator of :mod:`ident.estimation`, with the configured options.

        Every keyword hyperparameter of the estimator class may be set (e.g. ``noise_var``,
        ``initial_covariance``, ``forgetting``, ``gain``); ``known`` comes from the problem.
        The batch ones get the same weighting and variance inflation as the batch pipeline.
        """
        cls = self._estimator_class()
        options = dict(self.config.options)
        fixed = {"known", "record_every", "weighting", "feature_names"}
        allowed = set(cls._param_names()) - fixed
        unknown = sorted(set(options) - allowed)
        if unknown:
            raise InputError(
                f"unknown options {unknown} for estimator {self.config.estimator!r}; "
                f"it takes {sorted(allowed)}"
            )
        if "dt" in allowed and "dt" not in options and self.dt is not None:
            options["dt"] = self.dt
        if not self.recursive:
            options["weighting"] = self.config.estimator
            options["feature_names"] = self.problem.names
            if self.dt is not None:
                options.setdefault("variance_inflation", self.rowspec.noise_inflation(self.dt))
        return cls(**options, known=self.problem.known_base)

    # -- layout --------------------------------------------------------------------------------
    @property
    def uses_ddq(self) -> bool:
        return self.spec is None

    @property
    def columns(self) -> list[str]:
        names = self.robot.joint_names
        cols = ["t", *(f"q_{j}" for j in names), *(f"dq_{j}" for j in names)]
        if self.uses_ddq:
            cols += [f"ddq_{j}" for j in names]
        return cols + list(self.robot.sensor.axes)

    @property
    def width(self) -> int:
        return len(self.columns)

    @property
    def names(self) -> list[str]:
        return list(self.problem.names)

    @property
    def expressions(self) -> list[str]:
        return list(self.problem.expressions)

    def ready_message(self) -> dict[str, Any]:
        return {
            "type": "ready",
            "robot": self.robot.name,
            "estimator": self.config.estimator,
            "columns": self.columns,
            "row_width": self.width,
            "binary": "little-endian float64 rows of row_width values",
            "names": self.names,
            "expressions": self.expressions,
            "axes": list(self.robot.sensor.axes),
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
        if rows.shape[0] > MAX_BATCH_ROWS:
            raise ProtocolError(
                CLOSE_TOO_BIG, f"at most {MAX_BATCH_ROWS} rows per batch, got {rows.shape[0]}"
            )
        bad = np.argwhere(~np.isfinite(rows))
        if bad.size:
            i, j = bad[0]
            raise ProtocolError(
                CLOSE_INVALID,
                f"row {i} column {self.columns[j]} is {rows[i, j]}; samples must be finite",
            )
        t = rows[:, 0]
        if t[0] <= self.last_t or np.any(np.diff(t) <= 0):
            raise ProtocolError(
                CLOSE_INVALID, "sample times must be strictly increasing across batches"
            )
        return rows

    def process(self, rows: Array) -> dict[str, Any] | None:
        """Feed one validated batch; returns an estimate message when one is due."""
        _one_kernel_thread()
        from ident.regressors import base_wrench, sensor_rows

        n = self.robot.n_joints
        k = len(self.robot.sensor.axes)
        if rows.shape[0] == 0:
            return None
        t = rows[:, 0]
        q = rows[:, 1 : 1 + n]
        dq = rows[:, 1 + n : 1 + 2 * n]
        wrench = rows[:, -k:]
        if self.spec is None:
            ddq = rows[:, 1 + 2 * n : 1 + 3 * n]
            x = sensor_rows(self.robot, base_wrench(self.robot, q, dq, ddq), bias=self.config.bias)
            target = wrench
        else:
            if self.dt is None:
                if rows.shape[0] < 2:
                    raise ProtocolError(
                        CLOSE_INVALID,
                        "the first batch needs 2 samples to infer dt, or set dt in the config",
                    )
                self.dt = float(np.median(np.diff(t)))
                self.skip = self.rowspec.trim_samples(self.dt)
            from ident.filtering import central_rows

            x, target, self.filter_state = central_rows(
                self.robot,
                q,
                dq,
                wrench,
                dt=self.dt,
                spec=self.spec,
                state=self.filter_state,
                bias=self.config.bias,
            )
        self.n_samples += rows.shape[0]
        self.since_report += rows.shape[0]
        self.last_t = float(t[-1])
        start = 0
        if self.skip:  # the filter's start-up transient, dropped like the batch pipeline does
            start = min(self.skip, x.shape[0])
            self.skip -= start
        x, target = x[start:], target[start:]
        if x.shape[0] == 0:
            return self.report() if self.since_report >= self.config.report_every else None
        a, y = self.problem.columns(x, target)
        if self.estimator is None:
            self.estimator = self._new_estimator()  # now with the stream's dt
        if self.recursive:
            sum_sq = np.asarray(self.estimator.state_.sum_sq_innovation) if self.fitted else 0.0
            self.estimator.partial_fit(a, y)
            # prior prediction errors y - A beta_before, sample by sample, from the state
            self.err_sq += np.asarray(self.estimator.state_.sum_sq_innovation) - sum_sq
            self.last_error = np.asarray(self.estimator.innovation_)
            self.err_count += a.shape[0]
        else:
            if self.last_coef is not None:  # errors of the estimate last reported
                error = y - a @ self.last_coef
                self.err_sq += np.sum(error**2, axis=0)
                self.last_error = error[-1]
                self.err_count += a.shape[0]
            self.estimator.partial_fit(a, y)
        self.fitted = True
        if self.since_report >= self.config.report_every:
            return self.report()
        return None

    def report(self) -> dict[str, Any]:
        """The current estimates, their std and the prediction error since the last report."""
        self.since_report = 0
        if not self.fitted:
            return {
                "type": "estimate",
                "n_samples": self.n_samples,
                "t": None if self.n_samples == 0 else self.last_t,
                "names": self.names,
                "values": None,
                "std": None,
                "prediction_error": None,
                "note": "no estimate yet: "
                + ("no samples" if self.n_samples == 0 else "the filter is starting up")
                + (f" ({self.skip} samples to go)" if self.skip else ""),
            }
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", PoorExcitationWarning)
                coef = np.asarray(self.estimator.coef_, dtype=float)
        except NotExcitedError as exc:  # batch estimators before the data determine beta
            return {
                "type": "estimate",
                "n_samples": self.n_samples,
                "t": self.last_t,
                "names": self.names,
                "values": None,
                "std": None,
                "prediction_error": None,
                "note": f"no estimate yet: {exc}"[:300],
            }
        std = self.estimator.std_
        self.last_coef = coef
        rms = np.sqrt(self.err_sq / max(self.err_count, 1))
        message = {
            "type": "estimate",
            "n_samples": self.n_samples,
            "t": self.last_t,
            "warnings": [str(w.message)[:500] for w in caught],
            "names": self.names,
            "values": _clean(coef),
            "std": None if std is None else _clean(std),
            "prediction_error": {
                "axes": list(self.robot.sensor.axes),
                "rms": _clean(rms),
                "last": _clean(self.last_error),
                "n_samples": self.err_count,
                "rms_total": _clean(self.estimator.residual_rms_),
            },
        }
        self.err_sq[:] = 0.0
        self.err_count = 0
        return message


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
