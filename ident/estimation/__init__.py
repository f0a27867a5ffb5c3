"""Estimation: batch least squares, constrained (cvxpy) and recursive estimators.

- :mod:`.accumulate` -- constant-memory R factor (incremental QR) or normal equations;
- :mod:`.lstsq` -- OLS / two-step WLS with diagnostics, the known/unknown partition;
- :mod:`.constrained` -- cvxpy on the R factor: bounds, known values, physical consistency;
- :mod:`.recursive` -- the step functions of the paper's gradient law, RLS with forgetting and
  a random-walk Kalman filter, on a frozen state;
- :mod:`.online` -- their estimator classes (:class:`GradientLaw`, :class:`RecursiveLeastSquares`,
  :class:`KalmanFilter`);
- :mod:`.estimate` -- the :class:`Estimate` result and its JSON form.

From logs to rows to an Estimate is the use case of :mod:`ident.identification`.
"""

from ident.estimation.accumulate import Accumulation, accumulate, empty
from ident.estimation.constrained import ConstrainedLeastSquares
from ident.estimation.estimate import Estimate
from ident.estimation.lstsq import LeastSquares, solve_factor
from ident.estimation.online import GradientLaw, KalmanFilter, RecursiveLeastSquares
from ident.estimation.recursive import (
    RecursiveState,
    gradient_step,
    initial_state,
    kalman_step,
    rls_step,
)

__all__ = [
    "Accumulation",
    "ConstrainedLeastSquares",
    "Estimate",
    "GradientLaw",
    "KalmanFilter",
    "LeastSquares",
    "RecursiveLeastSquares",
    "RecursiveState",
    "accumulate",
    "empty",
    "gradient_step",
    "initial_state",
    "kalman_step",
    "rls_step",
    "solve_factor",
]
