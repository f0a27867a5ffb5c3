"""Online identification from samples that arrive in chunks: :class:`StreamIdentifier`.

The rows are the batch identification's (:class:`~ident.identification.rows.RowStream`: the
causal filter state carried between chunks, the start-up transient trimmed alike) and the
estimator is the method table's (:data:`~ident.identification.methods.METHODS`) fed with
``partial_fit`` through the same :class:`~ident.identification.fitting.Fitting`, so a stream
lands on the estimate :func:`~ident.identification.identify` gives for the same samples. Beside
the estimate it keeps the prediction error since the last report. The websocket
(:mod:`service.streaming`) wraps it with its wire protocol only.

Examples
--------
>>> ident = StreamIdentifier(planar3(), method="rls", dt=1e-3)     # doctest: +SKIP
>>> ident.feed(t, q, dq, wrench)                                   # doctest: +SKIP
>>> ident.report().values                                          # doctest: +SKIP
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError, NotExcitedError, PoorExcitationWarning
from ident.identification.fitting import Fitting
from ident.identification.methods import method_named
from ident.identification.plan import check_identifiable
from ident.identification.problem import make_problem
from ident.identification.rows import Rows, RowStream
from ident.identification.rowspec import RowSpec
from ident.identification.words import GRAVITY
from ident.robot import Robot

Array = NDArray[np.float64]
STREAM_FIXED = frozenset({"record_every"})
"""Estimator options a stream does not take (no path is recorded)."""


class PredictionError(NamedTuple):
    """Prior prediction errors ``y - A beta`` per measured axis.

    Attributes
    ----------
    rms : ndarray, shape (k,)
        Since the previous report (recursive methods: each sample's error before its update;
        batch methods: the errors of the estimate last reported).
    last : ndarray, shape (k,)
        Of the last sample.
    n_samples : int
        Samples in ``rms``.
    rms_total : ndarray, shape (k,)
        The estimator's own residual RMS over all samples.
    """

    rms: Array
    last: Array
    n_samples: int
    rms_total: Array


class StreamReport(NamedTuple):
    """The estimate of a stream now.

    Attributes
    ----------
    n_samples : int
        Samples received.
    t : float or None
        Time of the last sample received, s.
    values, std : ndarray, shape (c,), or None
        None while there is no estimate (``note`` says why); ``std`` also for the gradient law.
    warnings : tuple of str
        Poor-excitation warnings of this estimate.
    error : PredictionError or None
    note : str or None
    """

    n_samples: int
    t: float | None
    values: Array | None
    std: Array | None
    warnings: tuple[str, ...] = ()
    error: PredictionError | None = None
    note: str | None = None


STREAM_MODELS: tuple[str, ...] = ("wrench", GRAVITY)
"""The models a stream identifies: its samples carry the base wrench, no joint torques."""


class StreamIdentifier:
    """Identification of the base-wrench parameters from a stream of samples.

    Parameters
    ----------
    robot : Robot
    method : str
        A method of :data:`~ident.identification.methods.METHODS` (``rls``, ``kalman``,
        ``gradient``, ``ols``, ``wls``).
    options : mapping, optional
        The estimator's options (:attr:`Method.options` but ``record_every``); unknown ones
        are an :class:`InputError`.
    filter : str, optional
        As :meth:`RowSpec.parse`: a filter text, or an accelerations word (then every sample
        carries ``ddq``).
    known : mapping of str to float, optional
        Known standard (``m3``) or base (``beta2``) parameters.
    bias : bool
        Also estimate a constant sensor bias per axis.
    dt : float, optional
        Sample spacing, s (default: from the first chunk, which then needs 2 samples).
    model : {"wrench", "gravity"}
        Rows of the base wrench, or the gravity model's static rows (the samples with every
        ``|dq|`` below ``static_threshold`` rad/s; a stream of postures).
    static_threshold : float, optional
        Default :data:`~ident.identification.words.DEFAULT_STATIC_THRESHOLD`.

    Raises
    ------
    InputError, ParameterError
        On an unknown method, option, filter or parameter name (before any sample).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        method: str = "rls",
        options: Mapping[str, Any] | None = None,
        filter: str | None = None,
        known: Mapping[str, float] | None = None,
        bias: bool = False,
        dt: float | None = None,
        model: str = "wrench",
        static_threshold: float | None = None,
    ) -> None:
        if model not in STREAM_MODELS:
            raise InputError(
                f"a stream identifies the {' or '.join(STREAM_MODELS)} model (its samples carry "
                f"no joint torques), got {model!r}"
            )
        self.robot = robot
        self.method = method_named(method)
        self.options = dict(options or {})
        allowed = sorted(set(self.method.options) - STREAM_FIXED)
        unknown = sorted(set(self.options) - set(allowed))
        if unknown:
            raise InputError(
                f"unknown options {unknown} for estimator {method!r}; it takes {allowed}"
            )
        self.spec = RowSpec.parse(filter, bias=bias, model=model, static_threshold=static_threshold)
        self.problem = make_problem(robot, self.spec, known)
        check_identifiable(self.problem)
        self.dt = dt
        self.rows: RowStream | None = None
        self.fitting: Fitting | None = None
        self.n_samples = 0
        self.last_t = -math.inf
        self.last_coef: Array | None = None
        k = len(robot.sensor.axes)
        self.err_sq = np.zeros(k)
        self.err_count = 0
        self.last_error = np.zeros(k)

    @property
    def uses_accelerations(self) -> bool:
        """Whether every sample carries the joint accelerations."""
        return self.spec.uses_accelerations

    @property
    def names(self) -> tuple[str, ...]:
        return self.problem.names

    @property
    def expressions(self) -> tuple[str, ...]:
        return self.problem.expressions

    @property
    def pending(self) -> int | None:
        """Samples of the filter's start-up still to drop (None before ``dt`` is known)."""
        return None if self.rows is None else self.rows.skip

    def feed(self, t: Array, q: Array, dq: Array, wrench: Array, ddq: Array | None = None) -> None:
        """Take the next chunk of samples.

        ``t`` (m,) s, strictly increasing; ``q``, ``dq``, ``ddq`` (m, n) in the robot's joint
        order; ``wrench`` (m, k) on its measured axes in the sensor frame.
        """
        if t.shape[0] == 0:
            return
        if self.rows is None:
            self.rows = self._row_stream(t)
        rows = self.rows.push(t, q, dq, wrench, ddq=ddq)
        self.n_samples += t.shape[0]
        self.last_t = float(t[-1])
        if rows.t.size:
            self._fit(rows)

    def _row_stream(self, t: Array) -> RowStream:
        if self.dt is None and self.spec.filtered:
            if t.shape[0] < 2:
                raise InputError(
                    "the first batch needs 2 samples to infer dt, or set dt in the config"
                )
            self.dt = float(np.median(np.diff(t)))
        return RowStream(self.robot, self.spec, self.dt, self.problem.reduce)

    def _fit(self, rows: Rows) -> None:
        if self.fitting is None:  # now with the stream's dt
            options = dict(self.options)
            if "variance_inflation" in self.method.options:
                inflation = 1.0 if self.dt is None else self.spec.noise_inflation(self.dt)
                options.setdefault("variance_inflation", inflation)
            self.fitting = Fitting(self.method, self.problem, options, self.dt,
                                   n_groups=len(self.robot.sensor.axes), side=False)  # fmt: skip
            fitted = False
        else:
            fitted = True
        estimator = self.fitting.estimator
        if self.method.recursive:
            before = np.asarray(estimator.state_.sum_sq_innovation) if fitted else 0.0
            self.fitting.feed(rows)
            # prior prediction errors y - A beta_before, sample by sample, from the state
            self.err_sq += np.asarray(estimator.state_.sum_sq_innovation) - before
            self.last_error = np.asarray(estimator.innovation_)
            self.err_count += rows.a.shape[0]
            return
        if self.last_coef is not None:  # errors of the estimate last reported
            error = rows.y - rows.a @ self.last_coef
            self.err_sq += np.sum(error**2, axis=0)
            self.last_error = error[-1]
            self.err_count += rows.a.shape[0]
        self.fitting.feed(rows)

    def report(self) -> StreamReport:
        """The current estimate, its std and the prediction error since the last report."""
        if self.fitting is None:
            why = "no samples" if self.n_samples == 0 else "the filter is starting up"
            if self.pending:
                why += f" ({self.pending} samples to go)"
            t = None if self.n_samples == 0 else self.last_t
            return StreamReport(self.n_samples, t, None, None, note=f"no estimate yet: {why}")
        estimator = self.fitting.estimator
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", PoorExcitationWarning)
                coef = np.asarray(estimator.coef_, dtype=float)
        except NotExcitedError as exc:  # batch estimators before the data determine beta
            return StreamReport(
                self.n_samples, self.last_t, None, None, note=f"no estimate yet: {exc}"
            )
        std = estimator.std_
        self.last_coef = coef
        error = PredictionError(
            rms=np.sqrt(self.err_sq / max(self.err_count, 1)),
            last=np.array(self.last_error, dtype=float),
            n_samples=self.err_count,
            rms_total=np.asarray(estimator.residual_rms_, dtype=float),
        )
        self.err_sq = np.zeros_like(self.err_sq)
        self.err_count = 0
        return StreamReport(
            self.n_samples,
            self.last_t,
            coef,
            None if std is None else np.asarray(std, dtype=float),
            warnings=tuple(str(w.message) for w in caught),
            error=error,
        )
