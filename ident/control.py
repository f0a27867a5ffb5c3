"""Joint-space controllers: PD+, computed torque, Slotine-Li and composite adaptive.

Every controller has the same two methods, batched over time (python-control's "one
signature"): ``torque(robot, param, q, dq, q_d, dq_d, ddq_d, theta) -> tau`` and
``adaptation(robot, param, q, dq, ddq, wrench, tau, q_d, dq_d, ddq_d, theta) -> dtheta/dt``.
Model-based feedforward uses the current parameter estimate ``theta`` through a
:class:`Parameterization` ``pi = offset + E theta`` with a known/unknown partition (the paper's
Eqs. 7 and 12): known entries of ``theta`` are never adapted.

All laws share one reference form ``tau = Y(q, dq, dq_r, ddq_r) pi_hat + u_fb``
(``Y`` the Christoffel-consistent Slotine-Li regressor):

============  ============  ======================  =========================
controller    ``dq_r``      ``ddq_r``               ``u_fb``
============  ============  ======================  =========================
PD+ (Eq. 11)  ``dq_d``      ``ddq_d``               ``-Kp e - Kd de``
computed t.   ``dq``        ``ddq_d - Kp e - Kd de``  0
Slotine-Li    ``dq_d - L e``  ``ddq_d - L de``      ``-Kd s``, ``s = de + L e``
============  ============  ======================  =========================

with ``e = q - q_d``. Adaptation (Eq. 14 and the composite Eq. 19 with the sign that
``V = 1/2 (s^T M s + a~^T P^-1 a~)`` requires, so that ``dV/dt = -s^T Kd s - eps^T R eps``):
``dtheta_2/dt = -P (Y_2^T s + W_2^T R eps)``; ``sign="printed"`` uses
Eq. 19 as printed (``+P (...)``), which diverges. ``eps = W (offset + E theta) - F`` is the
base-wrench prediction error on the sensor's measured axes, or, with
``prediction="torque"``, the joint-torque prediction error ``Y(q, dq, ddq) pi_hat - tau``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident._kernels.control import (
    COMPOSITE_TORQUE,
    COMPOSITE_WRENCH,
    COMPUTED_TORQUE,
    PDPLUS,
    SLOTINE_LI,
    ControlSpec,
    adaptation_rate,
    control_torque,
)
from ident._kernels.kinematics import workspace
from ident._kernels.tree import pack_tree
from ident.arrays import per_entry
from ident.baseparams import BaseParameters
from ident.errors import InputError

Array = NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# parameterization


@dataclass(frozen=True, eq=False)
class Parameterization:
    """Parameters a controller or estimator works with: ``pi = offset + E theta``.

    Attributes
    ----------
    names : tuple of str
        Names of the b entries of ``theta`` (e.g. base-parameter expressions).
    matrix : ndarray, shape (p, b)
        ``E``: places ``theta`` into a standard parameter vector that has the same regressor
        products as the robot's (for base parameters: ones at the kept columns).
    offset : ndarray, shape (p,)
        Known standard parameters (e.g. ``my_i = 0``).
    known : ndarray of bool, shape (b,)
        Entries of ``theta`` known a priori (the paper's beta_1 / alpha_1); never adapted.
    model : str
        ``"wrench"`` or ``"torque"``: which regressor the parameters were made minimal for.
    """

    names: tuple[str, ...]
    matrix: Array
    offset: Array
    known: NDArray[np.bool_]
    model: str = "wrench"

    @classmethod
    def from_base(
        cls, base: BaseParameters, known: Sequence[int] | Sequence[str] = ()
    ) -> Parameterization:
        """From :func:`ident.baseparams.base_parameters`; ``known`` by index or name."""
        p = base.matrix.shape[1]
        b = base.n_base
        matrix = np.zeros((p, b))
        matrix[base.columns, np.arange(b)] = 1.0
        offset = np.zeros(p)
        for col, value in base.known.items():
            offset[col] = value
        mask = np.zeros(b, dtype=bool)
        for k in known:
            idx = base.names.index(k) if isinstance(k, str) else int(k)
            if not 0 <= idx < b:
                raise InputError(f"known base parameter index {k!r} out of range 0..{b - 1}")
            mask[idx] = True
        for arr in (matrix, offset, mask):
            arr.setflags(write=False)
        model = "torque" if base.model == "torque" else "wrench"
        return cls(tuple(base.names), matrix, offset, mask, model)

    @property
    def n(self) -> int:
        """Number of entries b of ``theta``."""
        return self.matrix.shape[1]

    def standard(self, theta: ArrayLike) -> Array:
        """The standard parameter vector ``offset + E theta`` (p,) (or (N, p) for (N, b))."""
        return self.offset + np.asarray(theta, dtype=float) @ self.matrix.T

    def values(self, pi: ArrayLike) -> Array:
        """``theta`` of standard parameters ``pi``: least squares ``E theta = pi - offset``.

        Exact for base parameters when ``pi`` is first regrouped; use
        :meth:`ident.baseparams.BaseParameters.values` for the true base parameters.
        """
        rhs = np.asarray(pi, dtype=float) - self.offset
        theta, *_ = np.linalg.lstsq(self.matrix, rhs, rcond=None)
        return theta


def adaptation_gain(value: ArrayLike | float, free: NDArray[np.bool_], what: str) -> Array:
    """An adaptation gain (b, b) from a scalar, (b,), (b, b), or (b_free,)/(b_free, b_free) for
    the unknown entries only (the known rows and columns are zero)."""
    b = free.shape[0]
    nf = int(free.sum())
    arr = np.asarray(value, dtype=float)
    if nf != b and arr.ndim > 0 and arr.shape[0] == nf:
        small = _gain(arr, nf, what)
        out = np.zeros((b, b))
        idx = np.flatnonzero(free)
        out[np.ix_(idx, idx)] = small
        return out
    out = _gain(arr, b, what, allow_zero=True)
    sub = out[np.ix_(free, free)]
    if sub.size and np.linalg.eigvalsh(sub).min() <= 0:
        raise InputError(f"{what} must be positive definite on the unknown parameters")
    return out


def _gain(value: ArrayLike | float, size: int, what: str, *, allow_zero: bool = False) -> Array:
    """A gain as an (size, size) matrix from a scalar, a diagonal (size,) or a matrix."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim < 2:
        mat = np.diag(per_entry(arr, size, what))
    elif arr.shape == (size, size):
        mat = arr.copy()
    else:
        raise InputError(
            f"{what} must be a scalar, shape ({size},) or ({size}, {size}); got {arr.shape!r}"
        )
    if not np.all(np.isfinite(mat)) or not np.allclose(mat, mat.T):
        raise InputError(f"{what} must be finite and symmetric, got {mat!r}")
    eig = np.linalg.eigvalsh(mat)
    if eig.min() < 0 or (not allow_zero and eig.min() <= 0):
        bound = ">= 0" if allow_zero else "> 0"
        kind = "semi-definite" if allow_zero else "definite"
        raise InputError(f"{what} must be positive {kind} ({bound}), eigenvalues {eig!r}")
    return mat


# ---------------------------------------------------------------------------------------------
# controllers


class Controller:
    """Common interface; subclasses set ``code`` and the gains.

    The kernels behind :meth:`torque` and :meth:`adaptation` are the ones the simulator runs.
    """

    code: int = -1
    adaptive: bool = False

    def kernel_gains(self, n: int, free, k: int):
        """``(Kp, Kd, Lambda, P, R, sign)`` as arrays for the compiled laws."""
        raise NotImplementedError

    def gradient_rows(self) -> int:
        return 0

    def torque(self, robot, param: Parameterization, q, dq, q_d, dq_d, ddq_d, theta) -> Array:
        """Commanded joint torques, (N, n), N·m.

        Parameters
        ----------
        robot : Robot
        param : Parameterization
        q, dq : array_like, shape (N, n)
            Measured joint positions (rad) and velocities (rad/s).
        q_d, dq_d, ddq_d : array_like, shape (N, n)
            Desired trajectory.
        theta : array_like, shape (N, b) or (b,)
            Current parameter estimates.
        """
        args = _prepare(robot, param, self, q, dq, q_d, dq_d, ddq_d, theta)
        tree, spec, arrays = args
        q, dq, q_d, dq_d, ddq_d, theta = arrays
        n = robot.n_joints
        out = np.empty((q.shape[0], n))
        ws = workspace(n)
        yb = np.empty((n, param.n))
        s = np.empty(n)
        for t in range(q.shape[0]):
            control_torque(
                tree, spec, q[t], dq[t], q_d[t], dq_d[t], ddq_d[t], theta[t], out[t], yb, s, ws
            )
        return out

    def adaptation(
        self, robot, param: Parameterization, q, dq, ddq, wrench, tau, q_d, dq_d, ddq_d, theta
    ) -> Array:
        """Parameter rates ``dtheta/dt``, (N, b) (zeros for non-adaptive controllers).

        ``wrench`` (N, k) is the measured base wrench on the sensor's axes (N, N·m); ``tau``
        (N, n) the joint torques the controller believes it applied; ``ddq`` (N, n) the joint
        accelerations (rad/s²).
        """
        tree, spec, arrays = _prepare(robot, param, self, q, dq, q_d, dq_d, ddq_d, theta)
        q, dq, q_d, dq_d, ddq_d, theta = arrays
        ddq = np.ascontiguousarray(np.broadcast_to(ddq, q.shape), dtype=float)
        tau = np.ascontiguousarray(np.broadcast_to(tau, q.shape), dtype=float)
        k = robot.sensor.matrix.shape[0]
        wrench = np.ascontiguousarray(np.broadcast_to(wrench, (q.shape[0], k)), dtype=float)
        n = robot.n_joints
        out = np.zeros((q.shape[0], param.n))
        ws = workspace(n)
        yb = np.empty((n, param.n))
        s = np.empty(n)
        tau_cmd = np.empty(n)
        eps = np.empty(max(k, n))
        for t in range(q.shape[0]):
            control_torque(
                tree, spec, q[t], dq[t], q_d[t], dq_d[t], ddq_d[t], theta[t], tau_cmd, yb, s, ws
            )
            adaptation_rate(
                tree, spec, q[t], dq[t], ddq[t], wrench[t], tau[t], theta[t], yb, s, out[t], eps, ws
            )
        return out


@dataclass(frozen=True)
class PDPlus(Controller):
    """PD+ (Eq. 11): ``tau = M^ ddq_d + C^(q, dq) dq_d + g^ - Kp e - Kd de``.

    Parameters
    ----------
    kp : float or array_like
        Proportional gain, N·m/rad (scalar, diagonal (n,) or (n, n)).
    kd : float or array_like
        Derivative gain, N·m·s/rad.
    """

    kp: ArrayLike | float = 10.0
    kd: ArrayLike | float = 5.0
    code = PDPLUS

    def kernel_gains(self, n, free, k):
        b = free.shape[0]
        return (
            _gain(self.kp, n, "kp", allow_zero=True),
            _gain(self.kd, n, "kd", allow_zero=True),
            np.zeros((n, n)),
            np.zeros((b, b)),
            np.zeros((1, 1)),
            1.0,
        )


@dataclass(frozen=True)
class ComputedTorque(Controller):
    """Computed torque: ``tau = M^ (ddq_d - Kp e - Kd de) + C^(q, dq) dq + g^``.

    Gains in 1/s² and 1/s (they act on the acceleration).
    """

    kp: ArrayLike | float = 100.0
    kd: ArrayLike | float = 20.0
    code = COMPUTED_TORQUE

    def kernel_gains(self, n, free, k):
        b = free.shape[0]
        return (
            _gain(self.kp, n, "kp", allow_zero=True),
            _gain(self.kd, n, "kd", allow_zero=True),
            np.zeros((n, n)),
            np.zeros((b, b)),
            np.zeros((1, 1)),
            1.0,
        )


@dataclass(frozen=True)
class SlotineLi(Controller):
    """Slotine-Li direct adaptive (Eqs. 13-15): ``dtheta_2/dt = -P Y_2^T s``.

    Parameters
    ----------
    kd : float or array_like
        Feedback gain on ``s``, N·m·s/rad.
    lam : float or array_like
        Lambda, 1/s.
    p : float or array_like
        Adaptation gain P, (b,) diagonal or (b, b).
    """

    kd: ArrayLike | float = 10.0
    lam: ArrayLike | float = 5.0
    p: ArrayLike | float = 1.0
    code = SLOTINE_LI
    adaptive = True

    def kernel_gains(self, n, free, k):
        return (
            np.zeros((n, n)),
            _gain(self.kd, n, "kd"),
            _gain(self.lam, n, "lam"),
            adaptation_gain(self.p, free, "p"),
            np.zeros((1, 1)),
            1.0,
        )


@dataclass(frozen=True)
class CompositeAdaptive(Controller):
    """Composite adaptive (Eqs. 18-19): ``dtheta_2/dt = -P (Y_2^T s + W_2^T R eps)``.

    Parameters
    ----------
    kd, lam, p : as :class:`SlotineLi`.
    r : float or array_like
        Prediction-error weight R, (k,) or (k, k) for the wrench (n for the torque variant);
        R = 0 gives Slotine-Li.
    prediction : {"wrench", "torque"}
        Base-wrench prediction error (the paper) or joint-torque prediction error
        (Slotine & Li's original composite law).
    sign : {"corrected", "printed"}
        ``"printed"`` uses Eq. 19 as printed, ``+P (...)``: unstable, for documentation.
    """

    kd: ArrayLike | float = 10.0
    lam: ArrayLike | float = 5.0
    p: ArrayLike | float = 1.0
    r: ArrayLike | float = 1.0
    prediction: str = "wrench"
    sign: str = "corrected"
    adaptive = True

    def __post_init__(self) -> None:
        if self.prediction not in ("wrench", "torque"):
            raise InputError(f"prediction must be 'wrench' or 'torque', got {self.prediction!r}")
        if self.sign not in ("corrected", "printed"):
            raise InputError(f"sign must be 'corrected' or 'printed', got {self.sign!r}")

    @property
    def code(self) -> int:  # type: ignore[override]
        return COMPOSITE_WRENCH if self.prediction == "wrench" else COMPOSITE_TORQUE

    def kernel_gains(self, n, free, k):
        rows = k if self.prediction == "wrench" else n
        return (
            np.zeros((n, n)),
            _gain(self.kd, n, "kd"),
            _gain(self.lam, n, "lam"),
            adaptation_gain(self.p, free, "p"),
            _gain(self.r, rows, "r", allow_zero=True),
            1.0 if self.sign == "corrected" else -1.0,
        )


def kernel_spec(controller: Controller, robot, param: Parameterization) -> ControlSpec:
    """The :class:`~ident._kernels.control.ControlSpec` the compiled laws take."""
    if param.matrix.shape[0] != robot.n_params:
        raise InputError(
            f"parameterization has {param.matrix.shape[0]} standard rows, robot {robot.name!r} "
            f"has {robot.n_params} parameters"
        )
    k = robot.sensor.matrix.shape[0]
    kp, kd, lam, p, r, sign = controller.kernel_gains(robot.n_joints, ~param.known, k)
    return law_spec(int(controller.code), kp, kd, lam, p, r, float(sign), param)


def law_spec(code: int, kp, kd, lam, gain, weight, sign: float, param: Parameterization):
    """A :class:`~ident._kernels.control.ControlSpec` from gains and a parameterization.

    Parameters
    ----------
    code : int
        The law (:data:`PDPLUS` .. :data:`COMPOSITE_TORQUE`, or the estimator's 0/1).
    kp, kd, lam : ndarray, shape (n, n)
    gain : ndarray, shape (b, b)
        Adaptation gain.
    weight : ndarray, shape (rows, rows)
        Prediction-error weight.
    sign : float
    param : Parameterization
    """
    index, value, count = sparse_columns(param.matrix)
    return ControlSpec(
        code=code,
        kp=np.ascontiguousarray(kp, dtype=float),
        kd=np.ascontiguousarray(kd, dtype=float),
        lam=np.ascontiguousarray(lam, dtype=float),
        gain=np.ascontiguousarray(gain, dtype=float),
        weight=np.ascontiguousarray(weight, dtype=float),
        sign=sign,
        matrix=np.ascontiguousarray(param.matrix),
        offset=np.ascontiguousarray(param.offset),
        free=np.ascontiguousarray(~param.known),
        e_index=index,
        e_value=value,
        e_count=count,
    )


def sparse_columns(matrix: Array):
    """``E`` (p, b) by columns: ``(index (b, w), value (b, w), count (b,))`` of its non-zeros.

    Base-parameter embeddings have one non-zero per column, so ``X E`` costs ``b`` reads
    instead of ``p b`` products in the compiled loop.
    """
    _p, b = matrix.shape
    nz = [np.flatnonzero(matrix[:, m]) for m in range(b)]
    width = max([1, *[len(z) for z in nz]])
    index = np.zeros((b, width), dtype=np.int64)
    value = np.zeros((b, width))
    count = np.zeros(b, dtype=np.int64)
    for m, z in enumerate(nz):
        index[m, : len(z)] = z
        value[m, : len(z)] = matrix[z, m]
        count[m] = len(z)
    return index, value, count


def _prepare(robot, param, controller, q, dq, q_d, dq_d, ddq_d, theta):
    n = robot.n_joints
    arrays = []
    for name, a in (("q", q), ("dq", dq), ("q_d", q_d), ("dq_d", dq_d), ("ddq_d", ddq_d)):
        a = np.atleast_2d(np.asarray(a, dtype=float))
        if a.ndim != 2 or a.shape[1] != n:
            raise InputError(f"{name} must have shape (N, {n}), got {a.shape!r}")
        arrays.append(a)
    big = max(a.shape[0] for a in arrays)
    arrays = [np.ascontiguousarray(np.broadcast_to(a, (big, n))) for a in arrays]
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    if theta.shape[1] != param.n:
        raise InputError(f"theta must have {param.n} entries per sample, got {theta.shape!r}")
    arrays.append(np.ascontiguousarray(np.broadcast_to(theta, (big, param.n))))
    return pack_tree(robot), kernel_spec(controller, robot, param), arrays
