"""An estimate against a log: :func:`predict`, and :func:`validate` for a held-out log.

The CLI (``ident identify --validate``) and the job worker (``validate_log_id``) attach the
validation to the estimate with :func:`validate`, so both write the same summary.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.estimation.estimate import Estimate
from ident.identification.problem import make_problem
from ident.identification.rows import check_log, iter_rows
from ident.identification.rowspec import RowSpec
from ident.identification.words import ACCEL, DEFAULT_FILTER, FILTERED, RESAMPLE_NONE
from ident.robot import Robot

Array = NDArray[np.float64]


class Prediction(NamedTuple):
    """Rows of a log and what an estimate predicts for them.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Times of the rows, s.
    measured, predicted : ndarray, shape (m, g)
        Per row group (measured axes and/or joint torques), N or N·m.
    """

    t: Array
    measured: Array
    predicted: Array


class Validation(NamedTuple):
    """A prediction and its summary (:func:`validation_summary` plus ``log`` and ``form``).

    ``prediction`` is None when only the summary came back (a validation on a cluster,
    :func:`~ident.identification.distributed.validate_on_cluster`).
    """

    prediction: Prediction | None
    summary: dict[str, Any]


class Validated(NamedTuple):
    """An estimate with its validation in ``diagnostics["validation"]``, and the validation."""

    estimate: Estimate
    validation: Validation


def predict(estimate: Estimate, robot: Robot, log, spec: RowSpec | None = None) -> Prediction:
    """Measured and predicted rows of ``log`` under ``estimate``.

    With the estimate's own row form by default (filtered rows compare filtered wrenches);
    pass ``RowSpec.parse("none")`` for raw wrenches when the log has accelerations.

    Raises
    ------
    InputError
        When the estimate does not fit the robot and model, or the log has no usable rows.
    """
    opts = estimate.options
    spec = spec or RowSpec(
        form=opts.get("form", FILTERED),
        filter=opts.get("filter") or DEFAULT_FILTER,
        model=estimate.model,
        bias=bool(opts.get("bias", False)),
        trim=opts.get("trim_s"),
        friction=opts.get("friction"),
        armature=bool(opts.get("armature", False)),
        resample=opts.get("resample", RESAMPLE_NONE),
        max_gap=opts.get("max_gap_s"),
        **_static_words(opts),
    )
    log = check_log(robot, log, spec)
    known = {**estimate.known}
    problem = make_problem(robot, spec, known, opts.get("log_gravity"))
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
    return Prediction(np.concatenate(ts), np.concatenate(meas), np.concatenate(pred))


def _static_words(options) -> dict:
    """The gravity model's ``static_threshold`` of an estimate's options (empty otherwise)."""
    threshold = options.get("static_threshold")
    return {} if threshold is None else {"static_threshold": float(threshold)}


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


def assess(estimate: Estimate, robot: Robot, log, *, name: str | None = None) -> Validation:
    """The prediction of ``log`` under ``estimate`` and its summary.

    Raw wrenches (rows with accelerations) when the log has accelerations, else the
    estimate's own row form. ``name`` (how the user knows the log) joins the summary.
    """
    spec = None
    if log.ddq is not None:
        opts = estimate.options
        spec = RowSpec(
            form=ACCEL,
            model=estimate.model,
            bias=bool(opts.get("bias")),
            friction=opts.get("friction"),
            armature=bool(opts.get("armature", False)),
            **_static_words(opts),
        )
    prediction = predict(estimate, robot, log, spec)
    summary = validation_summary(prediction.measured, prediction.predicted, estimate.data["groups"])
    if name is not None:
        summary["log"] = name
    summary["form"] = spec.form if spec is not None else estimate.options["form"]
    return Validation(prediction, summary)


def validate(estimate: Estimate, robot: Robot, log, *, name: str) -> Validated:
    """Assess ``estimate`` on a held-out ``log`` and attach the summary to its diagnostics."""
    return with_validation(estimate, assess(estimate, robot, log, name=name))


def with_validation(estimate: Estimate, validation: Validation) -> Validated:
    """``estimate`` with ``validation``'s summary in ``diagnostics["validation"]``."""
    diagnostics = {**estimate.diagnostics, "validation": validation.summary}
    return Validated(replace(estimate, diagnostics=diagnostics), validation)
