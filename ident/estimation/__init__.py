"""Estimation: batch least squares, constrained (cvxpy) and recursive estimators, the pipeline.

- :mod:`.accumulate` -- constant-memory R factor (incremental QR) or normal equations;
- :mod:`.lstsq` -- OLS / two-step WLS with diagnostics, the known/unknown partition;
- :mod:`.constrained` -- cvxpy on the R factor: bounds, known values, physical consistency;
- :mod:`.recursive` -- the paper's gradient law, RLS with forgetting, random-walk Kalman;
- :mod:`.estimate` -- the :class:`Estimate` result and its JSON form;
- :mod:`.rows`, :mod:`.filtered`, :mod:`.pipeline` -- logs to rows to an Estimate.
"""

from ident.estimation.accumulate import Accumulation, accumulate, empty
from ident.estimation.constrained import ConstrainedLeastSquares
from ident.estimation.estimate import Estimate
from ident.estimation.lstsq import LeastSquares, solve_factor
from ident.estimation.pipeline import METHODS, identify, predict, validation_summary
from ident.estimation.recursive import (
    GradientEstimator,
    KalmanFilter,
    RecursiveLeastSquares,
    RecursiveState,
    gradient_step,
    initial_state,
    kalman_step,
    rls_step,
)
from ident.estimation.rows import RowSpec

__all__ = [
    "METHODS",
    "Accumulation",
    "ConstrainedLeastSquares",
    "Estimate",
    "GradientEstimator",
    "KalmanFilter",
    "LeastSquares",
    "RecursiveLeastSquares",
    "RecursiveState",
    "RowSpec",
    "accumulate",
    "empty",
    "gradient_step",
    "identify",
    "initial_state",
    "kalman_step",
    "predict",
    "rls_step",
    "solve_factor",
    "validation_summary",
]
