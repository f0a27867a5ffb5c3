"""From logs to an :class:`~ident.estimation.estimate.Estimate`, in chunks.

``Log -> regressor rows on the measured axes (filtered, zero-phase or with accelerations)
-> base-parameter columns (+ optional sensor-bias columns) -> estimator -> Estimate``.

Rows are produced chunk by chunk (:mod:`ident.identification.rows`) and consumed at once, so the
memory of the batch methods is flat in the number of samples. Known standard parameters are
removed before the base parameters are computed (their contribution moves to the right-hand
side); known *base* parameters (``beta3=...``, the paper's Eqs. 7-10) are imposed by the
estimator. A constant-memory QR accumulation runs next to every estimator, so recursive fits
get the same diagnostics (rank, condition number, residual RMS per axis at the final estimate).

Examples
--------
>>> from ident.identification import identify               # doctest: +SKIP
>>> est = identify([log], planar3(), method="wls")          # doctest: +SKIP
>>> est.table()[0]["expression"]                            # doctest: +SKIP
'Izz3'
"""

from __future__ import annotations

import time as _time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError, NotExcitedError, PoorExcitationWarning
from ident.estimation.accumulate import accumulate, empty
from ident.estimation.constrained import ConstrainedLeastSquares
from ident.estimation.estimate import Estimate
from ident.estimation.lstsq import LeastSquares, solve_factor
from ident.estimation.online import GradientLaw, KalmanFilter, RecursiveLeastSquares
from ident.identification.problem import Problem, make_problem
from ident.identification.rows import check_log, iter_rows
from ident.identification.rowspec import RowSpec
from ident.identification.words import DEFAULT_FILTER, FILTERED
from ident.robot import Robot

Array = NDArray[np.float64]
METHODS: tuple[str, ...] = ("ols", "wls", "constrained", "gradient", "rls", "kalman")
RECURSIVE: tuple[str, ...] = ("gradient", "rls", "kalman")
MAX_PATH_POINTS = 2000


def make_estimator(
    method: str,
    problem: Problem,
    *,
    options: Mapping[str, Any] | None = None,
    dt: float | None = None,
):
    """The estimator for ``method`` with the problem's names and known base parameters."""
    opts = dict(options or {})
    # names in messages: "beta3 (Izz2 + 1*m3)", so a rank error says which physics is missing
    names = tuple(f"{n} ({e})" for n, e in zip(problem.names, problem.expressions, strict=True))
    if method in ("ols", "wls"):
        return LeastSquares(
            weighting=method,
            known=problem.known_base,
            feature_names=names,
            variance_inflation=opts.pop("variance_inflation", 1.0),
            accumulation=opts.pop("accumulation", "qr"),
            noise_std=opts.pop("noise_std", None),
        )
    if method == "constrained":
        physical = bool(opts.pop("physical", False))
        return ConstrainedLeastSquares(
            known=problem.known_base,
            physical=physical,
            base_matrix=problem.base.matrix if physical else None,
            standard_known=dict(problem.base.known) if physical else None,
            prior=opts.pop("prior", None),
            prior_weight=opts.pop("prior_weight", 1e-6),
            weighting=opts.pop("weighting", "wls" if problem.spec.model == "combined" else "ols"),
            lower=opts.pop("lower", None),
            upper=opts.pop("upper", None),
            feature_names=names,
            solver=opts.pop("solver", "CLARABEL"),
        )
    if method == "gradient":
        return GradientLaw(
            gain=opts.pop("gain", 1.0),
            dt=opts.pop("dt", dt or 1e-3),
            known=problem.known_base,
            initial=opts.pop("initial", None),
            record_every=opts.pop("record_every", 0),
        )
    if method == "rls":
        return RecursiveLeastSquares(
            forgetting=opts.pop("forgetting", 1.0),
            noise_var=opts.pop("noise_var", 1.0),
            max_trace=opts.pop("max_trace", None),
            known=problem.known_base,
            initial=opts.pop("initial", None),
            record_every=opts.pop("record_every", 0),
        )
    if method == "kalman":
        return KalmanFilter(
            process_noise=opts.pop("process_noise", 0.0),
            noise_var=opts.pop("noise_var", 1.0),
            known=problem.known_base,
            initial=opts.pop("initial", None),
            record_every=opts.pop("record_every", 0),
        )
    raise InputError(f"method must be one of {METHODS}, got {method!r}")


def identify(
    logs: Sequence[Any],
    robot: Robot,
    *,
    method: str = "ols",
    spec: RowSpec | None = None,
    known: Mapping[str, float] | None = None,
    physical: bool = False,
    prior: ArrayLike | None = None,
    options: Mapping[str, Any] | None = None,
    robot_spec: str | None = None,
    true_params: ArrayLike | None = None,
    log_names: Sequence[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Estimate:
    """Identify the base parameters of ``robot`` from one or more logs.

    Parameters
    ----------
    logs : sequence of Log
        Logs of the same robot (joints matched by name; the robot's measured axes used).
    robot : Robot
    method : {"ols", "wls", "constrained", "gradient", "rls", "kalman"}
    spec : RowSpec, optional
        How rows are formed (default: causal Butterworth-filtered base-wrench rows).
    known : mapping of str to float, optional
        Known standard parameters (``m3``) or base parameters (``beta6``).
    physical : bool
        Physically consistent standard parameters (implies ``method="constrained"``).
    prior : array_like, shape (10 n,), optional
        Prior standard parameters for the physical fit (e.g. ``robot.nominal``).
    options : mapping, optional
        Estimator options (``gain``, ``forgetting``, ``noise_var``, ``process_noise``,
        ``prior_weight``, ``lower``/``upper``, ``accumulation``).
    robot_spec : str, optional
        How the robot was given, stored in the estimate (default: its name).
    true_params : array_like, shape (10 n,), optional
        True standard parameters (simulated data): stored as ``true_values`` for reports.
    log_names : sequence of str, optional
        Names of the logs for the data summary.
    progress : callable, optional
        ``progress(samples_done, samples_total)`` after every chunk.

    Raises
    ------
    NotExcitedError
        When the data do not determine the parameters (with the rank and the directions).
    LogError, UnknownJointError, InputError
        On logs that do not fit the robot or the method.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    opts = dict(options or {})
    if physical and method != "constrained":
        if method not in ("ols", "wls"):
            raise InputError(f"physical consistency needs a batch method, not {method!r}")
        opts.setdefault("weighting", method)  # the physical fit keeps the asked weighting
        method = "constrained"
    spec = spec or RowSpec()
    if not logs:
        raise InputError("identify needs at least one log")
    logs = [check_log(robot, log, spec) for log in logs]
    problem = make_problem(robot, spec, known)
    if problem.base.n_base == 0:
        raise NotExcitedError(
            f"no parameter of the model is identifiable from the measured axes {robot.sensor.axes}",
            rank=0,
            n_params=0,
        )
    dts = [log.dt for log in logs]
    inflation = spec.noise_inflation(float(np.median(dts)))
    total = sum(log.n_samples for log in logs)
    if method in RECURSIVE:
        opts.setdefault("record_every", max(1, total // MAX_PATH_POINTS))
    if method in ("ols", "wls"):
        opts.setdefault("variance_inflation", inflation)
    if method == "constrained":
        opts["physical"] = physical
        if prior is not None:
            opts["prior"] = np.asarray(prior, dtype=float)
    user_gain = "gain" in opts
    estimator = make_estimator(method, problem, options=opts, dt=float(np.median(dts)))
    g = len(spec.group_names(robot))
    acc = empty(problem.n_columns, g, kind="qr")
    path_t: list[float] = []
    done_logs = 0
    n_used = 0
    started = _time.perf_counter()
    every = int(opts.get("record_every", 0))
    for log in logs:
        for t, a, y in iter_rows(robot, log, spec, problem.reduce):
            a = np.ascontiguousarray(a)
            if method == "gradient" and not user_gain and n_used == 0:
                estimator.set_params(gain=_default_gain(a))
            if method in RECURSIVE and every:
                first = (n_used // every + 1) * every - n_used - 1
                path_t.extend(t[first::every].tolist())
            estimator.partial_fit(a, y)
            if method in RECURSIVE:
                acc = accumulate(acc, a, y)
            n_used += a.shape[0]
            if progress is not None:
                progress(min(done_logs + round((t[-1] - log.t[0]) / log.dt) + 1, total), total)
        done_logs += log.n_samples
        if progress is not None:
            progress(done_logs, total)
    if n_used == 0:
        raise NotExcitedError(
            "no usable samples: every segment is shorter than the filter's start-up transient "
            f"({spec.trim_samples(float(np.median(dts)))} samples); use --trim 0 or longer logs",
            rank=0,
            n_params=problem.n_columns,
        )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PoorExcitationWarning)
        result = _collect(method, estimator, acc, problem, inflation)
    weak = [str(w.message) for w in caught if issubclass(w.category, PoorExcitationWarning)]
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    diagnostics = result["diagnostics"]
    if weak:
        diagnostics["warnings"] = weak
    diagnostics["wall_time_s"] = _time.perf_counter() - started
    true_values = None
    if true_params is not None:
        beta = problem.base.values(np.asarray(true_params, dtype=float))
        true_values = np.concatenate([beta, np.full(problem.n_bias, np.nan)])
    path = None
    if method in RECURSIVE:
        values = estimator.path_
        path = {"t": path_t[: values.shape[0]], "values": values.tolist()}
    options_out = {
        "form": spec.form,
        "filter": spec.filter_text,
        "model": spec.model,
        "bias": spec.bias,
        "trim_s": spec.trim,
        "physical": physical,
        "prior": prior is not None,
        "known_base": {f"beta{j + 1}": v for j, v in problem.known_base.items()},
        "noise_inflation": inflation,
        **{k: _plain_option(v) for k, v in opts.items() if k not in ("prior",)},
    }
    data = {
        "logs": list(log_names) if log_names else [f"log{i + 1}" for i in range(len(logs))],
        "n_logs": len(logs),
        "n_samples": int(total),
        "n_samples_used": int(n_used),
        "duration_s": float(sum(log.duration for log in logs)),
        "dt_s": float(np.median(dts)),
        "groups": list(spec.group_names(robot)),
    }
    return Estimate(
        robot=robot_spec or robot.name,
        robot_name=robot.name,
        joint_names=robot.joint_names,
        axes=robot.sensor.axes if spec.model != "torque" else (),
        model=spec.model,
        names=problem.names,
        expressions=problem.expressions,
        values=result["values"],
        std=result["std"],
        covariance=result["covariance"],
        method=method,
        options=options_out,
        diagnostics=diagnostics,
        data=data,
        known={robot.param_names[c]: v for c, v in problem.base.known.items()},
        columns=tuple(robot.param_names[c] for c in problem.base.columns),
        base_matrix=problem.base.matrix,
        standard=result.get("standard"),
        true_values=true_values,
        path=path,
    )


def _plain_option(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _default_gain(a: Array) -> Array:
    """``Gamma^-1`` giving every column a rate of about 10 1/s on the first chunk."""
    power = np.einsum("ngp,ngp->p", a, a) / max(a.shape[0], 1)
    return 10.0 / np.where(power > 0, power, 1.0)


def _collect(method, estimator, acc, problem, inflation) -> dict[str, Any]:
    names = problem.names
    if method in ("ols", "wls"):
        return {
            "values": estimator.coef_,
            "std": estimator.std_,
            "covariance": estimator.covariance_,
            "diagnostics": estimator.diagnostics_,
        }
    if method == "constrained":
        diag = estimator.diagnostics_
        return {
            "values": estimator.coef_,
            "std": estimator.std_,
            "covariance": estimator.covariance_,
            "standard": estimator.standard_,
            "diagnostics": diag,
        }
    # recursive: diagnostics of the data from the side accumulation, at the final estimate
    coef = estimator.coef_
    diag: dict[str, Any] = {"n_samples": int(estimator.n_samples_seen_)}
    group_rss = acc.group_rss(coef)
    diag["residual_rms"] = [float(v) for v in np.sqrt(group_rss / np.maximum(acc.n_rows, 1))]
    try:
        sol = solve_factor(*acc.factor(), acc.n_total, names=names,
                           variance_inflation=inflation)  # fmt: skip
        diag.update(
            rank=sol.rank,
            condition_number=sol.condition_number,
            scaled_condition_number=sol.scaled_condition_number,
            weak_directions=list(sol.weak),
            batch_values=[float(v) for v in sol.coef],
        )
    except NotExcitedError as exc:
        diag.update(rank=exc.rank, unidentifiable=list(exc.unidentifiable))
    cov = estimator.covariance_
    if cov is not None and estimator.noise_var == 1.0:
        # P is the covariance for unit noise variance: scale by the residual variance
        dof = max(acc.n_total - problem.n_columns, 1)
        cov = cov * float(group_rss.sum()) / dof * inflation
    std = np.full(coef.size, np.nan) if cov is None else np.sqrt(np.clip(np.diag(cov), 0, None))
    diag["innovation_rms"] = [float(v) for v in estimator.residual_rms_]
    return {"values": coef, "std": std, "covariance": cov, "diagnostics": diag}


def predict(
    estimate: Estimate, robot: Robot, log, spec: RowSpec | None = None
) -> tuple[Array, Array, Array]:
    """Measured and predicted rows of ``log`` under ``estimate``: ``(t, measured, predicted)``.

    With the estimate's own row form by default (filtered rows compare filtered wrenches);
    pass ``RowSpec.parse("none")`` for raw wrenches when the log has accelerations.
    """
    opts = estimate.options
    spec = spec or RowSpec(
        form=opts.get("form", FILTERED),
        filter=opts.get("filter") or DEFAULT_FILTER,
        model=estimate.model,
        bias=bool(opts.get("bias", False)),
        trim=opts.get("trim_s"),
    )
    log = check_log(robot, log, spec)
    known = {**estimate.known}
    problem = make_problem(robot, spec, known)
    if problem.n_columns != estimate.values.size:
        raise InputError(
            f"the estimate has {estimate.values.size} parameters but robot {robot.name!r} with "
            f"this model has {problem.n_columns}: wrong robot?"
        )
    ts, meas, pred = [], [], []
    for t, rows, target in iter_rows(robot, log, spec):
        a, y = problem.columns(rows, target)
        ts.append(t)
        meas.append(target)
        pred.append(a @ estimate.values + (target - y))
    if not ts:
        raise InputError("the validation log has no usable samples")
    return np.concatenate(ts), np.concatenate(meas), np.concatenate(pred)


def validation_summary(measured: Array, predicted: Array, groups: Sequence[str]) -> dict:
    """RMS of the prediction error per group, absolute and relative to the signal RMS (%)."""
    err = measured - predicted
    rms = np.sqrt(np.mean(err**2, axis=0))
    sig = np.sqrt(np.mean((measured - measured.mean(axis=0)) ** 2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(sig > 0, 100.0 * rms / sig, np.nan)
    return {
        "groups": list(groups),
        "rms": [float(v) for v in rms],
        "relative_rms_percent": [float(v) for v in rel],
        "n_samples": int(measured.shape[0]),
    }
