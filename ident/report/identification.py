"""Identification report: PNG plots and a short text summary of an :class:`Estimate`.

Files written into the report folder:

- ``estimates.png`` -- every estimate with its +-2 sigma bar, relative to the true value when
  known (simulated data) or to the estimate itself, in %;
- ``validation.png`` -- measured vs predicted wrench per axis on the validation data (the
  held-out log; without one, the first log of the fit);
- ``residuals.png`` -- the prediction residual per axis over time;
- ``recursive.png`` -- recursive estimates over time (recursive methods);
- ``summary.txt`` -- method, data, diagnostics and the parameter table
  (:func:`ident.report.summary.summary_text`, also what ``ident identify`` prints).

:func:`identification_report` is the report of ``ident identify --report`` and of a service
job (its figures): the same files from the same estimate and logs.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from ident.estimation.estimate import Estimate
from ident.identification.words import ACCEL
from ident.report.summary import summary_text

Array = NDArray[np.float64]


def plot_estimates(estimate: Estimate, path: str | os.PathLike) -> Path:
    """Estimates with +-2 sigma bars, in % of the reference (true value, else the estimate)."""
    values = estimate.values
    ref = estimate.true_values if estimate.true_values is not None else values
    ref = np.where(np.isfinite(ref), ref, values)
    scale = np.where(np.abs(ref) > 0, np.abs(ref), 1.0)
    rel = 100.0 * (values - ref) / scale
    bars = 200.0 * np.nan_to_num(estimate.std, nan=0.0) / scale
    n = values.size
    fig, ax = plt.subplots(figsize=(8, max(2.5, 0.28 * n + 1)))
    y = np.arange(n)
    ax.errorbar(rel, y, xerr=bars, fmt="o", ms=4, capsize=3, label="estimate +- 2 sigma")
    ax.axvline(
        0.0, color="k", lw=0.8, label="true value" if estimate.true_values is not None else None
    )
    labels = [
        f"{nm}: {ex}" if len(ex) < 28 else nm
        for nm, ex in zip(estimate.names, estimate.expressions, strict=True)
    ]
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    if estimate.true_values is not None:
        ax.set_xlabel("(estimate - true value) / |true value|, %")
    else:
        ax.set_xlabel("+-2 sigma about each estimate, % of |estimate| (no true values given)")
    ax.set_title(f"{estimate.robot_name}: {estimate.method} estimates")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, path)


def plot_validation(
    t: Array,
    measured: Array,
    predicted: Array,
    groups: Sequence[str],
    path: str | os.PathLike,
    *,
    title: str = "validation",
) -> Path:
    """Measured vs predicted per axis."""
    k = measured.shape[1]
    fig, axes = plt.subplots(k, 1, figsize=(9, 1.8 * k + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(t, measured[:, i], lw=1.0, label="measured")
        ax.plot(t, predicted[:, i], lw=1.0, ls="--", label="predicted")
        ax.set_ylabel(_unit(groups[i]), fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t, s")
    fig.tight_layout()
    return _save(fig, path)


def plot_residuals(
    t: Array, measured: Array, predicted: Array, groups: Sequence[str], path: str | os.PathLike
) -> Path:
    """Prediction residual per axis over time."""
    k = measured.shape[1]
    fig, axes = plt.subplots(k, 1, figsize=(9, 1.6 * k + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        r = measured[:, i] - predicted[:, i]
        ax.plot(t, r, lw=0.7)
        ax.set_ylabel(_unit(groups[i]), fontsize=8)
        ax.set_title(f"{groups[i]}: RMS {np.sqrt(np.mean(r**2)):.3g}", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t, s")
    fig.tight_layout()
    return _save(fig, path)


def plot_recursive(estimate: Estimate, path: str | os.PathLike) -> Path | None:
    """Recursive estimates over time, each divided by its reference (true, else final)."""
    if not estimate.path or not estimate.path.get("values"):
        return None
    t = np.asarray(estimate.path["t"], dtype=float)
    values = np.asarray(estimate.path["values"], dtype=float)
    n = min(t.size, values.shape[0])
    t, values = t[:n], values[:n]
    ref = estimate.true_values if estimate.true_values is not None else estimate.values
    ref = np.where(np.isfinite(ref) & (np.abs(ref) > 0), ref, 1.0)
    fig, ax = plt.subplots(figsize=(9, 4))
    for j in range(values.shape[1]):
        ax.plot(t, values[:, j] / ref[j], lw=1.0, label=estimate.names[j])
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("t, s")
    ax.set_ylabel("estimate / reference")
    ax.set_title(f"{estimate.method} estimates over time")
    ax.grid(alpha=0.3)
    if values.shape[1] <= 12:
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def write_report(
    estimate: Estimate,
    folder: str | os.PathLike,
    *,
    validation: tuple[Array, Array, Array] | None = None,
    validation_summary: dict | None = None,
    shown_on: str = "validation",
) -> list[Path]:
    """Write the plots and ``summary.txt`` into ``folder``; returns the files written.

    Parameters
    ----------
    estimate : Estimate
    folder : path-like
        Created if missing.
    validation : (t, measured, predicted), optional
        Rows of the validation data (:func:`ident.identification.predict`).
    validation_summary : dict, optional
        From :func:`ident.identification.validation_summary`.
    shown_on : str
        What ``validation`` is, for the figure's title.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    files = [plot_estimates(estimate, out / "estimates.png")]
    groups = estimate.data.get("groups") or [f"y{i + 1}" for i in range(99)]
    if validation is not None:
        t, meas, pred = validation
        title = f"{shown_on}: measured vs predicted"
        form = (validation_summary or {}).get("form", estimate.options.get("form"))
        if form != ACCEL:
            measured = {"wrench": "wrench", "gravity": "wrench", "torque": "joint torques"}
            what = measured.get(estimate.model, "wrench and joint torques")
            title += f" (filtered {what}, {estimate.options.get('filter') or 'rows'})"
        files.append(plot_validation(t, meas, pred, groups, out / "validation.png", title=title))
        files.append(plot_residuals(t, meas, pred, groups, out / "residuals.png"))
    rec = plot_recursive(estimate, out / "recursive.png")
    if rec is not None:
        files.append(rec)
    summary = out / "summary.txt"
    summary.write_text(summary_text(estimate, validation_summary))
    files.append(summary)
    return files


def identification_report(
    estimate: Estimate,
    robot: Any,
    folder: str | os.PathLike,
    *,
    validation: Any = None,
    fit_log: Any = None,
) -> list[Path]:
    """The report of an identification, the same for ``ident identify --report`` and a job.

    Measured vs predicted on the held-out log (``validation``, from
    :func:`ident.identification.validate`), else on ``fit_log`` (the first log of the fit,
    :func:`ident.identification.assess`); ``summary.txt`` is the summary ``ident identify``
    prints (with the held-out log's prediction error when there is one).

    Parameters
    ----------
    estimate : Estimate
    robot : Robot
        The robot of the fit (as mounted).
    folder : path-like
    validation : Validation, optional
        Its ``prediction`` may be None (a validation on a cluster): then the fit log is shown.
    fit_log : Log, optional
    """
    from ident.identification.validation import assess  # the rows: only when a log is shown

    summary = None if validation is None else validation.summary
    if validation is not None and validation.prediction is not None:
        return write_report(estimate, folder, validation=validation.prediction,
                            validation_summary=summary)  # fmt: skip
    shown = None if fit_log is None else assess(estimate, robot, fit_log).prediction
    return write_report(estimate, folder, validation=shown, validation_summary=summary,
                        shown_on="first log of the fit")  # fmt: skip


def _unit(group: str) -> str:
    if group.startswith("tau_"):
        return f"{group}, N·m"
    return f"{group}, {'N' if group.startswith('f') else 'N·m'}"


def _save(fig, path: str | os.PathLike) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
