"""Robust least squares: iteratively reweighted with Huber's weights (``--method irls``).

Outliers in a real log (a contact, a stale or corrupted sample, a torque spike of the drive)
pull ordinary least squares by their square. The Huber M-estimator weighs each row by
``w = min(1, k / |u|)`` with ``u = r / s`` its residual over the group's robust scale ``s``
(the median absolute residual / 0.6745, the standard deviation for Gaussian noise) and
``k`` = :data:`HUBER_K` (95 % efficiency on Gaussian noise): rows within ``k s`` count fully,
the others linearly instead of quadratically. The fit is iterated to its fixed point
(:data:`TOLERANCE`), one pass over the logs per iteration; each pass is a least-squares fit of
the rows scaled by ``sqrt(w)`` (with the groups weighted as ``wls`` weighs them), so the
estimate's covariance is that fit's, at the fixed point.

Passes hold the logs' residuals of one pass (``n_rows x groups`` floats) for the medians.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.identification.methods import Fit
from ident.identification.plan import Plan
from ident.identification.rows import iter_rows
from ident.identification.segments import SegmentCounts
from ident.robot import Robot

Array = NDArray[np.float64]

HUBER_K = 1.345
"""Huber's threshold in robust standard deviations: 95 % efficiency on Gaussian noise."""
MAD_TO_STD = 1.0 / 0.6745
"""The standard deviation of Gaussian noise per median absolute deviation."""
MAX_PASSES = 50
"""Passes over the logs at most (the first is the unweighted fit)."""
TOLERANCE = 1e-8
"""Converged when no value moves by more than this times its std between passes."""


class RobustFit(NamedTuple):
    """The fit at the fixed point, with what the iterations did.

    Attributes
    ----------
    fit : Fit
    n_rows : int
        Rows of one pass.
    counts : SegmentCounts
        What became of the logs' samples (of one pass).
    """

    fit: Fit
    n_rows: int
    counts: SegmentCounts


def huber_weights(standardized: Array) -> Array:
    """Huber's weights ``min(1, k / |u|)`` of standardized residuals ``u`` (any shape)."""
    magnitude = np.abs(standardized)
    with np.errstate(divide="ignore"):
        return np.where(magnitude > HUBER_K, HUBER_K / magnitude, 1.0)


def identify_irls(
    logs: Sequence[Any],
    robots: Sequence[Robot],
    plan: Plan,
    options: dict[str, Any],
    dt: float,
    inflation: float,
) -> RobustFit | None:
    """The Huber fit of ``plan`` on ``logs`` (in the robot's order; ``robots``: each log's).

    ``options``: the estimator's (:func:`~ident.identification.plan.solve_options`), ``dt``
    the logs' sample spacing, s; ``inflation`` the filter's noise inflation. None when the
    logs give no row.
    """
    coef: Array | None = None
    scale: Array | None = None
    history: list[float] = []
    passes = 0
    while passes < MAX_PASSES:
        passes += 1
        estimator = plan.method.build(plan.problem, options, dt)
        counts, n_rows, residuals = SegmentCounts(), 0, []
        for log, robot in zip(logs, robots, strict=True):
            for rows in iter_rows(robot, log, plan.spec, plan.problem.reduce, counts):
                a, y = np.ascontiguousarray(rows.a), rows.y
                if coef is not None:
                    r = y - a @ coef
                    residuals.append(np.abs(r))
                    root = np.sqrt(huber_weights(r / scale))
                    a, y = a * root[:, :, None], y * root
                estimator.partial_fit(a, y)
                n_rows += a.shape[0]
        if n_rows == 0:
            return None
        fit = plan.method.collect(estimator, estimator.accumulation_, plan.problem, inflation)
        if coef is None:  # the first pass: unweighted, its RMS residual the first scale
            scale = np.maximum(np.asarray(fit.diagnostics["residual_rms"], dtype=float), 1e-300)
        else:
            scale = np.maximum(MAD_TO_STD * np.median(np.concatenate(residuals), axis=0), 1e-300)
            moved = np.abs(fit.values - coef) / np.maximum(fit.std, 1e-300)
            history.append(float(np.max(moved)))
            if history[-1] < TOLERANCE:
                break
        coef = fit.values
    weights = huber_weights(np.concatenate(residuals) / scale) if residuals else np.ones(1)
    fit.diagnostics.update(
        robust={
            "loss": f"huber (k = {HUBER_K} robust std)",
            "passes": passes,
            "converged": bool(history and history[-1] < TOLERANCE),
            "scale": [float(s) for s in scale],
            "downweighted_fraction": float(np.mean(weights < 1.0)),
            "largest_move_in_std": history[-1] if history else None,
        }
    )
    return RobustFit(fit, n_rows, counts)
