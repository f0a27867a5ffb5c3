"""From logs to an :class:`~ident.estimation.estimate.Estimate`, in chunks: :func:`identify`.

``Log -> regressor rows on the measured axes (filtered, zero-phase or with accelerations)
-> base-parameter columns (+ optional sensor-bias columns) -> estimator -> Estimate``.

Rows are produced chunk by chunk (:mod:`ident.identification.rows`) and consumed at once, so
the memory of the batch methods is flat in the number of samples. Known standard parameters
are removed before the base parameters are computed (their contribution moves to the
right-hand side); known *base* parameters (``beta3=...``, the paper's Eqs. 7-10) are imposed
by the estimator. A constant-memory QR accumulation runs next to every recursive estimator, so
recursive fits get the same diagnostics (rank, condition number, residual RMS per axis at the
final estimate).

Examples
--------
>>> from ident.identification import identify               # doctest: +SKIP
>>> est = identify([log], planar3(), method="wls")          # doctest: +SKIP
>>> est.table()[0]["expression"]                            # doctest: +SKIP
'Izz3'
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError, NotExcitedError, PoorExcitationWarning
from ident.estimation.estimate import Estimate
from ident.identification.fitting import Fitting
from ident.identification.methods import METHODS, Fit, Method, method_named
from ident.identification.problem import Problem, make_problem
from ident.identification.rows import check_log, iter_rows
from ident.identification.rowspec import RowSpec
from ident.robot import Robot

Array = NDArray[np.float64]
MAX_PATH_POINTS = 2000


@dataclass(frozen=True, eq=False)
class IdentifyConfig:
    """The user's choices for one identification (:func:`identify`).

    Parameters
    ----------
    method : str
        A name of :data:`~ident.identification.methods.METHODS`: ``ols``, ``wls``,
        ``constrained``, ``gradient``, ``rls``, ``kalman``.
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
        ``prior_weight``, ``lower``/``upper``, ``accumulation``; see :attr:`Method.options`).
        Options the method's estimator does not take are ignored.
    robot_spec : str, optional
        How the robot was given, stored in the estimate (default: its name).
    true_params : array_like, shape (10 n,), optional
        True standard parameters (simulated data): stored as ``true_values`` for reports.
    log_names : sequence of str, optional
        Names of the logs for the data summary.
    progress : callable, optional
        ``progress(samples_done, samples_total)`` after every chunk.
    """

    method: str = "ols"
    spec: RowSpec | None = None
    known: Mapping[str, float] | None = None
    physical: bool = False
    prior: ArrayLike | None = None
    options: Mapping[str, Any] | None = None
    robot_spec: str | None = None
    true_params: ArrayLike | None = None
    log_names: Sequence[str] | None = None
    progress: Callable[[int, int], None] | None = None


class _Run(NamedTuple):
    """What :func:`identify` settles before the first row."""

    logs: list
    spec: RowSpec
    problem: Problem
    method: Method
    options: dict[str, Any]
    dt: float
    inflation: float
    total: int


def identify(
    logs: Sequence[Any], robot: Robot, config: IdentifyConfig | None = None, **choices: Any
) -> Estimate:
    """Identify the base parameters of ``robot`` from one or more logs.

    Parameters
    ----------
    logs : sequence of Log
        Logs of the same robot (joints matched by name; the robot's measured axes used).
    robot : Robot
    config : IdentifyConfig, optional
        The choices; keyword arguments named like its fields set or override them
        (``identify(logs, robot, method="wls", spec=RowSpec.parse("first:30"))``).

    Raises
    ------
    NotExcitedError
        When the data do not determine the parameters (with the rank and the directions).
    LogError, UnknownJointError, InputError
        On logs that do not fit the robot or the method.
    """
    config = replace(config, **choices) if config is not None else IdentifyConfig(**choices)
    run = _prepare(logs, robot, config)
    fitting = Fitting(run.method, run.problem, run.options, run.dt,
                      n_groups=len(run.spec.group_names(robot)))  # fmt: skip
    started = time.perf_counter()
    progress, done = config.progress, 0
    for log in run.logs:
        for rows in iter_rows(robot, log, run.spec, run.problem.reduce):
            fitting.feed(rows)
            if progress is not None:
                at = done + round((rows.t[-1] - log.t[0]) / log.dt) + 1
                progress(min(at, run.total), run.total)
        done += log.n_samples
        if progress is not None:
            progress(done, run.total)
    if fitting.n_rows == 0:
        raise NotExcitedError(
            "no usable samples: every segment is shorter than the filter's start-up transient "
            f"({run.spec.trim_samples(run.dt)} samples); use --trim 0 or longer logs",
            rank=0,
            n_params=run.problem.n_columns,
        )
    fit = _collect(fitting, run.inflation)
    fit.diagnostics["wall_time_s"] = time.perf_counter() - started
    return _estimate(robot, config, run, fitting, fit)


def _prepare(logs: Sequence[Any], robot: Robot, config: IdentifyConfig) -> _Run:
    """The method, the checked logs, the problem and the estimator's options."""
    method = method_named(config.method)
    options = dict(config.options or {})
    if config.physical:
        method = _physical(method, options)
    spec = config.spec or RowSpec()
    if not logs:
        raise InputError("identify needs at least one log")
    logs = [check_log(robot, log, spec) for log in logs]
    problem = make_problem(robot, spec, config.known)
    if problem.base.n_base == 0:
        raise NotExcitedError(
            f"no parameter of the model is identifiable from the measured axes {robot.sensor.axes}",
            rank=0,
            n_params=0,
        )
    dt = float(np.median([log.dt for log in logs]))
    inflation = spec.noise_inflation(dt)
    total = sum(log.n_samples for log in logs)
    if method.recursive:
        options.setdefault("record_every", max(1, total // MAX_PATH_POINTS))
    if "variance_inflation" in method.options:
        options.setdefault("variance_inflation", inflation)
    if "physical" in method.options:
        options["physical"] = config.physical
        if config.prior is not None:
            options["prior"] = np.asarray(config.prior, dtype=float)
    return _Run(logs, spec, problem, method, options, dt, inflation, total)


def _physical(method: Method, options: dict[str, Any]) -> Method:
    """The method of a physically consistent fit in place of ``method`` (keeps its weighting)."""
    constrained = METHODS["constrained"]
    if method is constrained:
        return method
    if method.recursive:
        raise InputError(f"physical consistency needs a batch method, not {method.name!r}")
    options.setdefault("weighting", method.name)
    return constrained


def _collect(fitting: Fitting, inflation: float) -> Fit:
    """The fit, with the poor-excitation warnings also kept in its diagnostics."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PoorExcitationWarning)
        fit = fitting.result(inflation)
    weak = [str(w.message) for w in caught if issubclass(w.category, PoorExcitationWarning)]
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if weak:
        fit.diagnostics["warnings"] = weak
    return fit


def _estimate(robot: Robot, config: IdentifyConfig, run: _Run, fitting: Fitting, fit: Fit):
    problem, spec = run.problem, run.spec
    true_values = None
    if config.true_params is not None:
        true_values = problem.true_values(config.true_params)
    return Estimate(
        robot=config.robot_spec or robot.name,
        robot_name=robot.name,
        joint_names=robot.joint_names,
        axes=robot.sensor.axes if spec.model != "torque" else (),
        model=spec.model,
        names=problem.names,
        expressions=problem.expressions,
        values=fit.values,
        std=fit.std,
        covariance=fit.covariance,
        method=run.method.name,
        options=_options_summary(config, run),
        diagnostics=fit.diagnostics,
        data=_data_summary(robot, config, run, fitting.n_rows),
        known={robot.param_names[c]: v for c, v in problem.base.known.items()},
        columns=tuple(robot.param_names[c] for c in problem.base.columns),
        base_matrix=problem.base.matrix,
        standard=fit.standard,
        true_values=true_values,
        path=fitting.path,
    )


def _options_summary(config: IdentifyConfig, run: _Run) -> dict[str, Any]:
    spec = run.spec
    return {
        "form": spec.form,
        "filter": spec.filter_text,
        "model": spec.model,
        "bias": spec.bias,
        "trim_s": spec.trim,
        "physical": config.physical,
        "prior": config.prior is not None,
        "known_base": {f"beta{j + 1}": v for j, v in run.problem.known_base.items()},
        "noise_inflation": run.inflation,
        **{k: _plain_option(v) for k, v in run.options.items() if k not in ("prior",)},
        **_joint_side_summary(spec),
    }


def _joint_side_summary(spec: RowSpec) -> dict[str, Any]:
    """``friction`` and ``armature`` when asked for (absent otherwise: older estimates alike)."""
    side = spec.joint_side
    return {} if side.empty else {"friction": side.text(), "armature": side.armature}


def _data_summary(robot: Robot, config: IdentifyConfig, run: _Run, n_used: int) -> dict:
    logs, names = run.logs, config.log_names
    return {
        "logs": list(names) if names else [f"log{i + 1}" for i in range(len(logs))],
        "n_logs": len(logs),
        "n_samples": int(run.total),
        "n_samples_used": int(n_used),
        "duration_s": float(sum(log.duration for log in logs)),
        "dt_s": run.dt,
        "groups": list(run.spec.group_names(robot)),
    }


def _plain_option(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
