"""Online identification from samples that arrive in chunks: :class:`StreamIdentifier`.

The rows are the batch identification's (:class:`~ident.identification.rows.RowStream`: the
causal filter state carried between chunks, the start-up transient trimmed alike) and the
estimator is the method table's (:data:`~ident.identification.methods.METHODS`) fed with
``partial_fit`` through the same :class:`~ident.identification.fitting.Fitting`, so a stream
lands on the estimate :func:`~ident.identification.identify` gives for the same samples. Beside
the estimate it keeps the prediction error since the last report. The websocket
(:mod:`ident_service.streaming`) wraps it with its wire protocol only.

Examples
--------
>>> ident = StreamIdentifier(planar3(), method="rls", dt=1e-3)     # doctest: +SKIP
>>> ident.feed(t, q, dq, wrench)                                   # doctest: +SKIP
>>> ident.report().values                                          # doctest: +SKIP
"""

from __future__ import annotations

import itertools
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
from ident.identification.words import DEFAULT_MAX_GAP_STEPS, DEFAULT_METHOD, RESAMPLE_MEDIAN
from ident.robot import Robot

Array = NDArray[np.float64]
STREAM_FIXED = frozenset({"record_every"})
"""Estimator options a stream does not take (no path is recorded)."""


class PredictionError(NamedTuple):
    """Prior prediction errors ``y - A beta`` per row group (measured axes, joint torques).

    Attributes
    ----------
    rms : ndarray, shape (g,)
        Since the previous report (recursive methods: each sample's error before its update;
        batch methods: the errors of the estimate last reported).
    last : ndarray, shape (g,)
        Of the last sample.
    n_samples : int
        Samples in ``rms``.
    rms_total : ndarray, shape (g,)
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


class StreamIdentifier:
    """Identification of the base parameters from a stream of samples.

    The rows are the batch identification's for the same words: the wrench, torque or
    combined model, with joint friction and armature for the torque rows. A step longer than
    ``max_gap`` (default :data:`~ident.identification.words.DEFAULT_MAX_GAP_STEPS` steps
    ``dt``) starts a new segment, as in a batch log: the filter starts afresh and its start-up
    is trimmed again. Resampling needs the whole log, so a stream refuses it.

    Parameters
    ----------
    robot : Robot
    method : str
        A method of :data:`~ident.identification.methods.METHODS` (``rls``, ``kalman``,
        ``gradient``, ``ols``, ``wls``; default
        :data:`~ident.identification.words.DEFAULT_METHOD`, the batch identification's).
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
    model : {"wrench", "torque", "combined", "gravity"}
        The row groups (the torque rows need ``tau`` in every chunk); ``gravity``: the
        gravity model's static rows of the base wrench (the samples with every ``|dq|`` below
        ``static_threshold`` rad/s; a stream of postures).
    friction : str, optional
        ``--friction`` words (torque and combined models; default: the model's, as
        :meth:`RowSpec.parse`; ``none``: no friction).
    armature : bool, optional
        Estimate each joint's rotor inertia (torque and combined models; default: the
        model's, as :meth:`RowSpec.parse`).
    resample : str, optional
        ``"auto"`` (default) or ``"none"``: a stream takes its stamps as they come (it cannot
        resample a log it has not seen).
    max_gap : float, optional
        A step longer than this, s, starts a new segment.
    static_threshold : float, optional
        Default :data:`~ident.identification.words.DEFAULT_STATIC_THRESHOLD`.
    trim : float, optional
        Seconds dropped at the start of each segment (default: the filter's start-up).

    Raises
    ------
    InputError, ParameterError
        On an unknown method, option, filter or parameter name, friction or armature asked of
        the wrench model, or a resampling (before any sample).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        method: str = DEFAULT_METHOD,
        options: Mapping[str, Any] | None = None,
        filter: str | None = None,
        known: Mapping[str, float] | None = None,
        bias: bool = False,
        dt: float | None = None,
        model: str = "wrench",
        friction: str | None = None,
        armature: bool | None = None,
        resample: str | None = None,
        max_gap: float | None = None,
        static_threshold: float | None = None,
        trim: float | None = None,
    ) -> None:
        self.robot = robot
        self.method = method_named(method)
        self.options = dict(options or {})
        allowed = sorted(set(self.method.options) - STREAM_FIXED)
        unknown = sorted(set(self.options) - set(allowed))
        if unknown:
            raise InputError(f"unknown options {unknown} for method {method!r}; it takes {allowed}")
        self.spec = RowSpec.parse(
            filter, bias=bias, model=model, friction=friction, armature=armature,
            resample=resample, max_gap=max_gap, static_threshold=static_threshold, trim=trim,
        )  # fmt: skip
        if self.spec.resample == RESAMPLE_MEDIAN:  # auto: a stream's stamps as they come
            raise InputError(
                f"resample={self.spec.resample!r} needs the whole log; a stream takes its stamps "
                "as they come: send uniformly spaced samples (or identify the log as a job)"
            )
        self.problem = make_problem(robot, self.spec, known)
        check_identifiable(self.problem)
        self.groups = self.spec.group_names(robot)
        self.dt = dt
        self.rows: RowStream | None = None
        self.fitting: Fitting | None = None
        self.n_samples = 0
        self.last_t = -math.inf
        self.last_coef: Array | None = None
        k = len(self.groups)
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

    def feed(
        self,
        t: Array,
        q: Array,
        dq: Array,
        wrench: Array | None,
        ddq: Array | None = None,
        tau: Array | None = None,
    ) -> None:
        """Take the next chunk of samples.

        ``t`` (m,) s, strictly increasing; ``q``, ``dq``, ``ddq``, ``tau`` (m, n) in the
        robot's joint order; ``wrench`` (m, k) on its measured axes in the sensor frame (None
        for the torque model). A gap longer than ``max_gap`` starts a new segment.
        """
        if t.shape[0] == 0:
            return
        self.infer_dt(t)
        limit = self.spec.max_gap
        if limit is None and self.dt is not None:
            limit = DEFAULT_MAX_GAP_STEPS * self.dt
        steps = np.diff(np.concatenate([[self.last_t], t]))  # the first: inf
        starts = {0} if self.rows is None else set()
        if limit is not None:
            starts |= set(np.flatnonzero(steps > limit).tolist())
        for a, b in itertools.pairwise(sorted(starts | {0, t.shape[0]})):
            if a in starts:  # a new segment: the filter starts afresh, its start-up trimmed
                self.rows = RowStream(self.robot, self.spec, self.dt, self.problem.reduce)
            sl = slice(a, b)
            rows = self.rows.push(t[sl], q[sl], dq[sl], _part(wrench, sl), ddq=_part(ddq, sl),
                                  tau=_part(tau, sl))  # fmt: skip
            self.n_samples += b - a
            self.last_t = float(t[b - 1])
            if rows.t.size:
                self._fit(rows)

    def infer_dt(self, t: Array) -> None:
        """``dt`` from the first chunk when the config gave none (the filtered forms): the
        median step of ``t`` (s, shape (m,)); once set, later calls change nothing. A caller
        that splits a batch into several :meth:`feed` calls gives it the whole batch first, so
        that the split does not change the estimate."""
        if self.dt is None and self.spec.filtered:
            if t.shape[0] < 2:
                raise InputError(
                    "the first batch needs 2 samples to infer dt, or set dt in the config"
                )
            self.dt = float(np.median(np.diff(t)))

    def _fit(self, rows: Rows) -> None:
        if self.fitting is None:  # now with the stream's dt
            options = dict(self.options)
            if "variance_inflation" in self.method.options:
                inflation = 1.0 if self.dt is None else self.spec.noise_inflation(self.dt)
                options.setdefault("variance_inflation", inflation)
            self.fitting = Fitting(self.method, self.problem, options, self.dt,
                                   n_groups=len(self.groups), side=False)  # fmt: skip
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


def _part(x: Array | None, sl: slice) -> Array | None:
    return None if x is None else x[sl]
