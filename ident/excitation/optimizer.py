"""The optimization problem of an excitation design and its SLSQP run."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from ident.excitation.criterion import ExcitationCriterion
from ident.excitation.limits import LinearConstraints
from ident.excitation.series import GridMaps

Array = NDArray[np.float64]


class BudgetSpent(Exception):
    """The evaluation budget is spent (raised out of the optimizer to stop it)."""


class DesignProblem:
    """The optimization problem in ``x = [z.ravel(), s]``: value, gradient, feasibility.

    ``z`` (n, k) are the free Fourier coefficients of every joint, ``s`` (n,) the start
    posture (absent when it is fixed). The gradient follows from the criterion's gradient
    with respect to the motion through the linear grid maps. Every evaluation counts against
    ``max_evaluations``; the best feasible point seen is kept (``best_x``, ``best_f``).
    """

    def __init__(
        self,
        criterion: ExcitationCriterion,
        maps: GridMaps,
        constraints: LinearConstraints,
        n_joints: int,
        k: int,
        start: Array | None,
        max_evaluations: int,
    ) -> None:
        self.criterion = criterion
        self.maps = maps
        self.constraints = constraints
        self.n, self.k = n_joints, k
        self.fixed_start = start
        self.max_evaluations = max_evaluations
        self.evaluations = 0
        self.best_x: Array | None = None
        self.best_f = np.inf
        self.last: tuple[Array, float, Array] | None = None

    def split(self, x: Array) -> tuple[Array, Array]:
        z = x[: self.n * self.k].reshape(self.n, self.k)
        start = x[self.n * self.k :] if self.fixed_start is None else self.fixed_start
        return z, start

    def join(self, z: Array, start: Array) -> Array:
        return np.concatenate([z.ravel(), start if self.fixed_start is None else []])

    def evaluate(self, x: Array) -> tuple[float, Array]:
        if self.last is not None and np.array_equal(self.last[0], x):
            return self.last[1], self.last[2]
        if self.evaluations >= self.max_evaluations:
            raise BudgetSpent
        self.evaluations += 1
        z, start = self.split(x)
        m = self.maps
        grad = self.criterion.gradient(*m.motion(z, start))
        gz = m.position.T @ grad.q + m.velocity.T @ grad.dq + m.acceleration.T @ grad.ddq
        parts = [gz.T.ravel()]
        if self.fixed_start is None:
            parts.append(grad.q.sum(axis=0))
        f = grad.value.log_det
        g = np.concatenate(parts)
        self.last = (x.copy(), f, g)
        scale = np.maximum(np.abs(self.constraints.bound), 1.0)
        if f < self.best_f and np.all(self.constraints.slack(x) >= -1e-9 * scale):
            self.best_f, self.best_x = f, x.copy()
        return f, g


def minimize_slsqp(
    problem: DesignProblem,
    x0: Array,
    constraints: LinearConstraints,
    max_iterations: int,
    callback: Callable[[Array], None],
) -> scipy.optimize.OptimizeResult:
    """SLSQP on ``problem`` from ``x0`` under the linear ``constraints`` (analytic Jacobians)."""
    return scipy.optimize.minimize(
        lambda x: problem.evaluate(x)[0],
        x0,
        jac=lambda x: problem.evaluate(x)[1],
        method="SLSQP",
        constraints=[
            {"type": "ineq", "fun": constraints.slack, "jac": lambda x: -constraints.matrix}
        ],
        options={"maxiter": max_iterations, "ftol": 1e-10},
        callback=callback,
    )
