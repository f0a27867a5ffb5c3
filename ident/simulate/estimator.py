"""The online estimator in the loop: the paper's gradient law on the base-wrench error.

``dtheta_2/dt = -Gamma^-1 W_2^T eps`` with ``eps = W (offset + E theta) - F`` on the sensor's
measured axes (Eq. 6; Eq. 10 with known parameters). Its estimates feed the feedforward of a
model-based controller (PD+ or computed torque, Section IV-A). Integrated together with the
plant by :func:`ident.simulate.simulate`.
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


def no_estimator_spec(robot, param: Parameterization) -> ControlSpec:
    """A disabled estimator (code 0) with the right array shapes."""
    return _estimator_spec(0, np.zeros((param.n, param.n)), robot, param)


def _estimator_spec(code: int, gain, robot, param: Parameterization) -> ControlSpec:
    n = robot.n_joints
    z = np.zeros((n, n))
    return law_spec(code, z, z, z, gain, np.eye(robot.sensor.matrix.shape[0]), 1.0, param)


@njit(cache=True, fastmath=FAST, inline="always")
def estimator_rate(tree, spec, q, dq, ddq, wrench, theta, dtheta, eps, ws):
    """``dtheta/dt`` (b,) and the prediction error ``eps`` (k,) (returns 0.0; the loop bounds
    the stiffness, see :func:`ident.simulate._loop.evaluate`)."""
    gain, free = spec.gain, spec.free
    b = theta.shape[0]
    k = wrench.shape[0]
    for m in range(b):
        dtheta[m] = 0.0
    if spec.code == 0:
        return 0.0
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
    return 0.0
