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
from collections.abc import Callable, Sequence
from dataclasses import replace
from functools import partial
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError, PoorExcitationWarning
from ident.estimation.estimate import Estimate
from ident.identification import sanity, uncertainty
from ident.identification.fitting import Fitting
from ident.identification.methods import Fit
from ident.identification.plan import (
    IdentifyConfig,
    Plan,
    log_gravities,
    make_plan,
    robot_under,
    solve_options,
)
from ident.identification.provenance import provenance_record
from ident.identification.robust import identify_irls
from ident.identification.rows import check_log, iter_rows
from ident.identification.rowspec import RowSpec
from ident.identification.segments import SegmentCounts, nothing_usable
from ident.identification.selection import select, selects, weighted, with_selection
from ident.identification.summary import LogSummary, merge_summaries, pairwise_tree, summarize_log
from ident.identification.words import RESAMPLE_NONE
from ident.robot import Robot

Array = NDArray[np.float64]


class _Data(NamedTuple):
    """What the logs were, for the estimate's data summary and the solve's options."""

    n_logs: int
    n_samples: int
    n_rows: int
    duration: float
    dt: float
    inflation: float
    options: dict[str, Any]
    segments: SegmentCounts | None = None


def identify(
    logs: Sequence[Any], robot: Robot, config: IdentifyConfig | None = None, **choices: Any
) -> Estimate:
    """Identify the base parameters of ``robot`` from one or more logs.

    A batch method (``ols``, ``wls``, ``constrained``) accumulates every log on its own
    (:func:`~ident.identification.summary.summarize_log`), merges the accumulations as a
    fixed binary tree and solves once (:func:`solve_summary`): the steps that
    :func:`~ident.identification.distributed.identify_on_cluster` runs on a cluster. A
    recursive method runs through the logs in order.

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
    if not logs:
        raise InputError("identify needs at least one log")
    plan = make_plan(robot, config)
    logs = [check_log(robot, log, plan.spec) for log in logs]
    found = sanity.check_logs(logs, robot, config.log_names)  # units, limits: before the fit
    sanity.emit(found)
    robots = _log_robots(robot, config, len(logs))
    started = time.perf_counter()
    selection, cv = None, selects(config.select, plan.spec)
    if cv:
        selection = select(logs, robots, plan.problem, plan.spec, weighted=weighted(plan),
                           progress=_select_progress(config, logs))  # fmt: skip
        if selection is not None:
            config = replace(config, spec=selection.choice.spec(plan.spec))
            plan = make_plan(robot, config)
    jackknife = None
    if cv and uncertainty.applies(plan):
        jackknife = uncertainty.block_jackknife(logs, robots, plan.problem, plan.spec,
                                                weighted=weighted(plan))  # fmt: skip
    if plan.method.recursive:
        estimate = _identify_recursive(logs, robots, config, plan, started)
        return _warned(_honest(estimate, selection, jackknife), found)
    if plan.method.passes:
        estimate = _identify_passes(logs, robots, config, plan, started)
        return _warned(_honest(estimate, selection, jackknife), found)
    total, done = sum(log.n_samples for log in logs), 0
    summaries = []
    for log, under in zip(logs, robots, strict=True):
        report = None
        if config.progress is not None:
            report = partial(_report, config.progress, done, total)
        summaries.append(summarize_log(under, plan, log, report))
        done += log.n_samples
        if config.progress is not None:
            config.progress(done, total)
    summary = pairwise_tree(summaries, merge_summaries)
    estimate = solve_summary(robot, config, plan, summary, started)
    return _warned(_honest(estimate, selection, jackknife), found)


def _honest(estimate: Estimate, selection: Any, jackknife: Any) -> Estimate:
    """The estimate with the selection's record and the std the data support."""
    return uncertainty.with_uncertainty(with_selection(estimate, selection), jackknife)


def _select_progress(
    config: IdentifyConfig, logs: Sequence[Any]
) -> Callable[[int, int], None] | None:
    """The selection's passes on the progress bar: its samples once per pass, then the fit's."""
    if config.progress is None:
        return None
    total = sum(log.n_samples for log in logs)
    progress = config.progress
    return lambda done, passes: progress(done * total // passes, total)


def _warned(estimate: Estimate, found: tuple[sanity.SanityWarning, ...]) -> Estimate:
    """The estimate with the logs' sanity warnings ahead of its own (``estimate.warnings``)."""
    if not found:
        return estimate
    return replace(estimate, warnings=(*found, *estimate.warnings))


def _log_robots(robot: Robot, config: IdentifyConfig, n_logs: int) -> list[Robot]:
    """The robot of every log: under its own gravity (``config.log_gravity``) or the robot's."""
    gravities = log_gravities(robot, config)
    if gravities is None:
        return [robot] * n_logs
    if len(gravities) != n_logs:
        raise InputError(
            f"log_gravity gives {len(gravities)} gravity vectors for {n_logs} logs: give one "
            "per log, in the logs' order"
        )
    return [robot_under(robot, g) for g in gravities]


def _report(progress: Callable[[int, int], None], before: int, total: int, done: int) -> None:
    progress(min(before + done, total), total)


def solve_summary(
    robot: Robot, config: IdentifyConfig, plan: Plan, summary: LogSummary, started: float
) -> Estimate:
    """The estimate from the merged :class:`LogSummary` of every log of a batch method.

    Parameters
    ----------
    robot : Robot
    config : IdentifyConfig
    plan : Plan
        Of ``robot`` and ``config`` (:func:`~ident.identification.plan.make_plan`).
    summary : LogSummary
        Of all the logs, merged in their order.
    started : float
        :func:`time.perf_counter` when the run began (for ``wall_time_s``).

    Raises
    ------
    NotExcitedError
        When no log gave a usable row, or the rows do not determine the parameters.
    """
    data = _data(plan, summary.n_logs, summary.n_samples, summary.durations, summary.dts)
    data = data._replace(n_rows=summary.n_rows, segments=summary.segments)
    if summary.acc is None:
        _no_rows(plan, data.dt, summary.segments)
    estimator = plan.method.build(plan.problem, data.options, data.dt)

    def fit() -> Fit:
        estimator.from_accumulation(summary.acc, summary.n_rows)
        return plan.method.collect(estimator, summary.acc, plan.problem, data.inflation)

    result = _collect(fit)
    result.diagnostics["wall_time_s"] = time.perf_counter() - started
    return _estimate(robot, config, plan, data, result, None)


def _identify_recursive(
    logs: list, robots: list[Robot], config: IdentifyConfig, plan: Plan, started: float
) -> Estimate:
    """A recursive method through the logs in order, with the side accumulation's diagnostics."""
    robot = plan.problem.robot
    total = sum(log.n_samples for log in logs)
    data = _data(plan, len(logs), total, [log.duration for log in logs], [log.dt for log in logs])
    fitting = Fitting(plan.method, plan.problem, data.options, data.dt, n_groups=plan.n_groups)
    progress, done, counts = config.progress, 0, SegmentCounts()
    for log, under in zip(logs, robots, strict=True):
        for rows in iter_rows(under, log, plan.spec, plan.problem.reduce, counts):
            fitting.feed(rows)
            if progress is not None:
                at = done + round((rows.t[-1] - log.t[0]) / log.dt) + 1
                progress(min(at, total), total)
        done += log.n_samples
        if progress is not None:
            progress(done, total)
    if fitting.n_rows == 0:
        _no_rows(plan, data.dt, counts)
    fit = _collect(partial(fitting.result, data.inflation))
    fit.diagnostics["wall_time_s"] = time.perf_counter() - started
    data = data._replace(n_rows=fitting.n_rows, segments=counts)
    return _estimate(robot, config, plan, data, fit, fitting.path)


def _identify_passes(
    logs: list, robots: list[Robot], config: IdentifyConfig, plan: Plan, started: float
) -> Estimate:
    """A method of several passes over the rows (``irls``), in one process."""
    total = sum(log.n_samples for log in logs)
    data = _data(plan, len(logs), total, [log.duration for log in logs], [log.dt for log in logs])
    found = _collect(partial(identify_irls, logs, robots, plan, data.options, data.dt,
                             data.inflation), lambda r: None if r is None else r.fit)  # fmt: skip
    if found is None:
        _no_rows(plan, data.dt, None)
    found.fit.diagnostics["wall_time_s"] = time.perf_counter() - started
    if config.progress is not None:
        config.progress(total, total)
    data = data._replace(n_rows=found.n_rows, segments=found.counts)
    return _estimate(plan.problem.robot, config, plan, data, found.fit, None)


def _data(
    plan: Plan, n_logs: int, n_samples: int, durations: Sequence[float], dts: Sequence[float]
) -> _Data:
    """The logs' summary (rows used: 0 until known) with the options that depend on them."""
    dt = float(np.median(dts))
    inflation = plan.spec.noise_inflation(dt)
    options = solve_options(plan, inflation, n_samples)
    return _Data(n_logs, n_samples, 0, float(sum(durations)), dt, inflation, options)


def _no_rows(plan: Plan, dt: float, counts: SegmentCounts | None) -> None:
    """Raise the error naming the option that left no usable row (``--max-gap``, ``--trim``)."""
    raise nothing_usable(plan.spec, counts or SegmentCounts(), dt, plan.problem.n_columns)


def _collect(fit: Callable[[], Any], fit_of: Callable[[Any], Fit | None] = lambda r: r) -> Any:
    """The result of ``fit()``, with the poor-excitation warnings also kept in the diagnostics
    of its :class:`Fit` (``fit_of(result)``); a warning repeated (by the passes of ``irls``)
    is issued and kept once."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PoorExcitationWarning)
        result = fit()
    unique = list({(str(w.message), w.category): w for w in caught}.values())
    weak = [str(w.message) for w in unique if issubclass(w.category, PoorExcitationWarning)]
    for w in unique:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    target = fit_of(result)
    if weak and target is not None:
        target.diagnostics["warnings"] = weak
    return result


def _estimate(
    robot: Robot,
    config: IdentifyConfig,
    plan: Plan,
    data: _Data,
    fit: Fit,
    path: dict[str, list] | None,
) -> Estimate:
    problem, spec = plan.problem, plan.spec
    true_values = None
    if config.true_params is not None:
        true_values = problem.true_values(config.true_params)
    estimate = Estimate(
        robot=config.robot_spec or robot.name,
        robot_name=robot.name,
        joint_names=robot.joint_names,
        axes=robot.sensor.axes if spec.has_wrench else (),
        model=spec.model,
        names=problem.names,
        expressions=problem.expressions,
        values=fit.values,
        std=fit.std,
        covariance=fit.covariance,
        method=plan.method.name,
        options=_options_summary(config, plan, data),
        diagnostics=fit.diagnostics,
        data=_data_summary(robot, config, plan, data),
        known={robot.param_names[c]: v for c, v in problem.base.known.items()},
        columns=tuple(robot.param_names[c] for c in problem.base.columns),
        base_matrix=problem.base.matrix,
        standard=fit.standard,
        true_values=true_values,
        path=path,
        provenance=provenance_record(
            robot,
            spec,
            robot_spec=config.robot_spec,
            dt=data.dt,
            log_gravity=log_gravities(robot, config),
        ),
    )
    found = sanity.check_estimate(estimate)  # a relative std above 100 %
    sanity.emit(found, stacklevel=5)  # the caller of identify, solve_summary's too
    return replace(estimate, warnings=found) if found else estimate


def _options_summary(config: IdentifyConfig, plan: Plan, data: _Data) -> dict[str, Any]:
    spec = plan.spec
    return {
        "form": spec.form,
        "filter": spec.filter_text,
        "model": spec.model,
        "bias": spec.bias,
        "trim_s": spec.trim,
        "physical": config.physical,
        "prior": config.prior is not None,
        "select": config.select,
        "known_base": {f"beta{j + 1}": v for j, v in plan.problem.known_base.items()},
        "noise_inflation": data.inflation,
        **{k: _plain_option(v) for k, v in data.options.items() if k not in ("prior",)},
        **_joint_side_summary(spec),
        **_segments_summary(spec),
        **_static_summary(config, plan),
    }


def _segments_summary(spec: RowSpec) -> dict[str, Any]:
    """``resample`` and ``max_gap_s`` when not at their defaults (older estimates alike)."""
    out: dict[str, Any] = {}
    if spec.resample != RESAMPLE_NONE:
        out["resample"] = spec.resample
    if spec.max_gap is not None:
        out["max_gap_s"] = spec.max_gap
    return out


def _static_summary(config: IdentifyConfig, plan: Plan) -> dict[str, Any]:
    """``static_threshold`` (gravity model) and ``log_gravity`` when given (absent otherwise)."""
    out: dict[str, Any] = {}
    if plan.spec.static:
        out["static_threshold"] = plan.spec.static_threshold
    gravities = log_gravities(plan.problem.robot, config)
    if gravities is not None:
        out["log_gravity"] = [[float(x) for x in g] for g in gravities]
    return out


def _joint_side_summary(spec: RowSpec) -> dict[str, Any]:
    """``friction`` and ``armature`` when asked for (absent otherwise: older estimates alike)."""
    side = spec.joint_side
    return {} if side.empty else {"friction": side.text(), "armature": side.armature}


def _data_summary(robot: Robot, config: IdentifyConfig, plan: Plan, data: _Data) -> dict:
    names = config.log_names
    return {
        "logs": list(names) if names else [f"log{i + 1}" for i in range(data.n_logs)],
        "n_logs": data.n_logs,
        "n_samples": int(data.n_samples),
        "n_samples_used": int(data.n_rows),
        **({} if data.segments is None else data.segments.as_dict()),
        "duration_s": data.duration,
        "dt_s": data.dt,
        "groups": list(plan.spec.group_names(robot)),
    }


def _plain_option(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
