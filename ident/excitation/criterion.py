"""How well a motion excites a model's base parameters: the criterion and its gradient.

The regressor is the base-parameter regressor of the model (wrench: the base wrench on the
sensor's measured axes; torque: the joint torques; combined: both rows stacked, unweighted),
stacked over a time grid: ``A`` of shape (M * rows, b). With ``D`` the diagonal of its column
norms, the column-scaled regressor ``A_s = A D^-1`` has unit columns, so it does not depend
on the parameters' units, and ``trace(A_s^T A_s) = b`` whatever the motion. Two numbers:

- the condition number ``cond(A_s)`` (what users quote; 1 is ideal), and
- the criterion that is optimized, ``f = -log det(A_s^T A_s) / b`` (>= 0). With the trace
  fixed, the determinant is largest exactly when all singular values are equal, so ``f`` is
  0 if and only if ``cond(A_s) = 1``: a smooth surrogate of the condition number (D-optimality
  of the scaled problem). The condition number itself is not differentiable where its extreme
  singular values cross, which stalls gradient-based optimizers.

``f`` and its gradient with respect to ``q, dq, ddq`` at every grid time come from one
regressor evaluation plus ``3 n`` for the derivatives of the regressor (finite differences,
exact in ``ddq`` where the regressor is linear).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ident.baseparams import BaseParameters, base_parameters, stacked_regressor
from ident.blas import one_blas_thread
from ident.errors import NotExcitedError
from ident.robot import Robot

Array = NDArray[np.float64]

_STEP = 1e-6  # forward-difference step in q (rad) and dq (rad/s)


@dataclass(frozen=True)
class CriterionValue:
    """The excitation criteria of one motion.

    Attributes
    ----------
    log_det : float
        ``f = -log det(A_s^T A_s) / b`` (>= 0, smaller is better), the optimized criterion.
    condition : float
        ``cond(A_s)`` of the column-scaled base regressor (>= 1, smaller is better).
    """

    log_det: float
    condition: float

    def to_dict(self) -> dict[str, float]:
        return {"log_det": self.log_det, "condition_number": self.condition}


@dataclass(frozen=True)
class CriterionGradient:
    """``f`` and its gradient with respect to the motion at every grid time.

    Attributes
    ----------
    value : CriterionValue
    q, dq, ddq : ndarray, shape (M, n)
        ``df / dq(t_k)`` etc.
    """

    value: CriterionValue
    q: Array
    dq: Array
    ddq: Array


class ExcitationCriterion:
    """The criterion of :mod:`ident.excitation.criterion` for one robot and model.

    Parameters
    ----------
    robot : Robot
    model : {"wrench", "torque", "combined"}
    base : BaseParameters, optional
        Default ``base_parameters(robot, model)`` (the robot's known parameters removed).
    """

    def __init__(self, robot: Robot, model: str = "wrench", base: BaseParameters | None = None):
        self.robot = robot
        self.model = model
        self.base = base if base is not None else base_parameters(robot, model)

    def regressor(self, q: Array, dq: Array, ddq: Array) -> Array:
        """The stacked base regressor at the states given (N, n): shape (N, rows, b)."""
        x = stacked_regressor(self.robot, self.model, q, dq, ddq)
        rows = x.shape[0] // q.shape[0]
        return self.base.regressor(x).reshape(q.shape[0], rows, self.base.n_base)

    def value(self, q: Array, dq: Array, ddq: Array) -> CriterionValue:
        """Both criteria of the motion sampled at ``q, dq, ddq`` (N, n)."""
        with one_blas_thread():
            return self._evaluate(self.regressor(q, dq, ddq), gradient=False)[0]

    def gradient(self, q: Array, dq: Array, ddq: Array) -> CriterionGradient:
        """``f``, the condition number, and ``df`` with respect to every sample of the motion."""
        with one_blas_thread():
            return self._gradient(q, dq, ddq)

    def _gradient(self, q: Array, dq: Array, ddq: Array) -> CriterionGradient:
        a = self.regressor(q, dq, ddq)
        value, g = self._evaluate(a, gradient=True)
        n_samples, n = q.shape
        out = []
        for which, step in ((0, _STEP), (1, _STEP), (2, 1.0)):
            # one regressor call for the n shifted copies of the motion (joint i in block i)
            states = [np.tile(x, (n, 1)) for x in (q, dq, ddq)]
            shifted = states[which].reshape(n, n_samples, n)
            shifted[np.arange(n), :, np.arange(n)] += step
            da = (self.regressor(*states).reshape(n, *a.shape) - a) / step
            out.append(np.einsum("nrb,inrb->ni", g, da))
        return CriterionGradient(value, *out)

    def _evaluate(self, a: Array, *, gradient: bool) -> tuple[CriterionValue, Array | None]:
        stacked = a.reshape(-1, a.shape[-1])
        b = stacked.shape[1]
        norms = np.linalg.norm(stacked, axis=0)
        if np.any(norms == 0):
            missing = [self.base.names[j] for j in np.flatnonzero(norms == 0)]
            raise NotExcitedError(
                f"the motion does not excite {missing} at all", unidentifiable=missing
            )
        scaled = stacked / norms
        q_factor, r = scipy.linalg.qr(scaled, mode="economic")
        diag = np.abs(np.diag(r))
        if diag.min() <= 1e-14 * diag.max():
            raise NotExcitedError(
                "the motion does not excite the base parameters: the regressor is rank deficient"
            )
        singular = scipy.linalg.svdvals(r)
        value = CriterionValue(
            log_det=float(-2.0 * np.log(diag).sum() / b),
            condition=float(singular[0] / singular[-1]),
        )
        if not gradient:
            return value, None
        # f = -(1/b) [log det(A^T A) - sum_j log |a_j|^2]
        # df/dA = -(2/b) [A (A^T A)^-1 - A D^-2],  A (A^T A)^-1 = Q_A R_A^-T (A = Q_A R_A)
        # with A = A_s D: Q_A = Q, R_A = R D, so A (A^T A)^-1 = Q R^-T D^-1.
        first = scipy.linalg.solve_triangular(r, q_factor.T, lower=False).T  # Q R^-T
        g = -(2.0 / b) * (first - scaled) / norms
        return value, g.reshape(a.shape)
