"""The online estimators in the loop, on the base-wrench error.

``eps = W (offset + E theta) - F`` on the sensor's measured axes. The paper's gradient law is
``dtheta_2/dt = -Gamma^-1 W_2^T eps`` (Eq. 6; Eq. 10 with known parameters); the least-squares
law (Ciliz and Narendra, the paper's [21]) is ``dtheta_2/dt = -P W_2^T eps`` with
``dP/dt = -P W_2^T W_2 P``, ``P(0) = P_0``, whose estimate is the regularized least squares of
everything seen so far: ``theta(t) = (P_0^-1 + int W^T W)^-1 (P_0^-1 theta(0) + int W^T F)``.
Their estimates feed the feedforward of a model-based controller (PD+ or computed torque,
Section IV-A). Integrated together with the plant by :func:`ident.simulate.simulate`; the
least-squares law's ``P`` (b x b, row-major) joins the state after theta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from ident._kernels.control import ControlSpec, wrench_in_theta
from ident._kernels.flags import FAST
from ident.control import Parameterization, adaptation_gain, law_spec
from ident.errors import InputError


@dataclass(frozen=True)
class OnlineGradientLaw:
    """Gradient law ``dtheta_2/dt = -Gamma^-1 W_2^T eps`` (Eqs. 6 and 10), integrated in the loop.

    Not to be confused with :class:`ident.estimation.GradientLaw`, the discrete-time
    estimator of the same law on logged rows; this one is part of the simulated closed loop.

    Parameters
    ----------
    gain : float or array_like
        ``Gamma^-1``: a scalar, its diagonal (b,) or a (b, b) matrix (units of theta² per
        (wrench² s)).
    """

    gain: ArrayLike | float = 1.0

    def kernel_spec(self, robot, param: Parameterization) -> ControlSpec:
        """A :class:`~ident._kernels.control.ControlSpec` with code 1 and ``gain = Gamma^-1``."""
        if param.matrix.shape[0] != robot.n_params:
            raise InputError(
                f"parameterization has {param.matrix.shape[0]} rows, robot has {robot.n_params}"
            )
        g = adaptation_gain(self.gain, ~param.known, "estimator gain")
        return _estimator_spec(1, g, robot, param)


GRADIENT = 1
LEAST_SQUARES = 2


@dataclass(frozen=True)
class OnlineLeastSquares:
    """Least-squares law ``dtheta_2/dt = -P W_2^T eps``, ``dP/dt = -P W_2^T W_2 P``, in the loop.

    With computed torque this is Ciliz and Narendra's indirect adaptive controller (the paper's
    [21]), here on the base wrench.

    Parameters
    ----------
    gain : float or array_like
        ``P_0``: a scalar, its diagonal (b,) or a (b, b) matrix (units of theta² per
        (wrench² s)); the initial estimate's weight is ``P_0^-1``.
    """

    gain: ArrayLike | float = 10.0

    def kernel_spec(self, robot, param: Parameterization) -> ControlSpec:
        """A :class:`~ident._kernels.control.ControlSpec` with code 2 and ``gain = P_0``."""
        if param.matrix.shape[0] != robot.n_params:
            raise InputError(
                f"parameterization has {param.matrix.shape[0]} rows, robot has {robot.n_params}"
            )
        g = adaptation_gain(self.gain, ~param.known, "least-squares P0")
        return _estimator_spec(LEAST_SQUARES, g, robot, param)


def state_size(spec: ControlSpec) -> int:
    """Entries the estimator adds to the state after theta: ``b * b`` for least squares."""
    return spec.gain.size if spec.code == LEAST_SQUARES else 0


def no_estimator_spec(robot, param: Parameterization) -> ControlSpec:
    """A disabled estimator (code 0) with the right array shapes."""
    return _estimator_spec(0, np.zeros((param.n, param.n)), robot, param)


def _estimator_spec(code: int, gain, robot, param: Parameterization) -> ControlSpec:
    n = robot.n_joints
    z = np.zeros((n, n))
    return law_spec(code, z, z, z, gain, np.eye(robot.sensor.matrix.shape[0]), 1.0, param)


@njit(cache=True, fastmath=FAST, inline="always")
def current_gain(spec, cov):
    """The gain (b, b) acting now: ``Gamma^-1``, or the least-squares law's ``P`` from ``cov``."""
    if spec.code != LEAST_SQUARES:
        return spec.gain
    b = spec.gain.shape[0]
    out = np.empty((b, b))
    for m in range(b):
        for c in range(b):
            out[m, c] = cov[m * b + c]
    return out


@njit(cache=True, fastmath=FAST, inline="always")
def estimator_rate(tree, spec, q, dq, ddq, wrench, theta, dtheta, eps, ws, cov, dcov):
    """``dtheta/dt`` (b,), ``dP/dt`` into ``dcov`` (b*b, least squares) and the prediction error
    ``eps`` (k,) (returns 0.0; the loop bounds the stiffness, see
    :func:`ident.simulate._loop.evaluate`)."""
    free = spec.free
    b = theta.shape[0]
    k = wrench.shape[0]
    for m in range(b):
        dtheta[m] = 0.0
    for m in range(dcov.shape[0]):
        dcov[m] = 0.0
    if spec.code == 0:
        return 0.0
    gain = current_gain(spec, cov)
    wb = np.empty((k, b))
    off = wrench_in_theta(tree, spec, q, dq, ddq, wb, ws)
    for r in range(k):
        acc = off[r] - wrench[r]
        for m in range(b):
            acc += wb[r, m] * theta[m]
        eps[r] = acc
    g = np.zeros(b)
    for m in range(b):
        acc = 0.0
        for r in range(k):
            acc += wb[r, m] * eps[r]
        g[m] = acc
    for m in range(b):
        if free[m]:
            acc = 0.0
            for c in range(b):
                if free[c]:
                    acc += gain[m, c] * g[c]
            dtheta[m] = -acc
    if spec.code == LEAST_SQUARES:  # dP = -(P W^T)(W P) on the unknown entries
        pw = np.zeros((b, k))
        for m in range(b):
            if free[m]:
                for r in range(k):
                    acc = 0.0
                    for c in range(b):
                        if free[c]:
                            acc += gain[m, c] * wb[r, c]
                    pw[m, r] = acc
        for m in range(b):
            for c in range(b):
                acc = 0.0
                for r in range(k):
                    acc += pw[m, r] * pw[c, r]
                dcov[m * b + c] = -acc
    return 0.0
