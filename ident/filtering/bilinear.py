"""Filtered regressor with ``L`` and ``s L`` from the same bilinear transform (O(dt²)).

``L`` and ``s L`` are discretized by the same bilinear (Tustin) transform, so the discrete
identity ``L[F] = L[G] pi - (s L)[H] pi`` holds to O(dt²) (the trapezoidal derivative). The
causal form carries its state explicitly; the zero-phase form filters forward (``s L`` for
``H``) and then backward with ``L`` on both sides.

Examples
--------
>>> import numpy as np
>>> from ident.robot import planar3
>>> robot = planar3()
>>> t = np.arange(0, 1, 1e-3)[:, None]
>>> q = np.sin(t) * np.ones((1, 3)); dq = np.cos(t) * np.ones((1, 3))
>>> rows, target, state = bilinear_rows(robot, q, dq, np.zeros((1000, 3)), dt=1e-3)
>>> rows.shape, target.shape
((1000, 3, 30), (1000, 3))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.filtering.design import (
    FilterSpec,
    FirstOrder,
    backward,
    design,
    sosfilt_time_major,
    steady_zi,
)
from ident.regressors import (
    append_bias_columns,
    gravity_and_momentum,
    joint_arrays,
    sensor_rows,
)
from ident.robot import Robot

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BilinearState:
    """Causal filter state between chunks: ``zi`` of ``L[F]``, ``L[G]`` and ``(sL)[H]``.

    Shapes ``(n_sections, 2, k)``, ``(n_sections, 2, k * p)``, ``(n_sections, 2, k * p)``
    for k measured axes and p standard parameters.
    """

    zi_f: Array
    zi_g: Array
    zi_h: Array
    n_samples_seen: int


def bilinear_rows(
    robot: Robot,
    q: ArrayLike,
    dq: ArrayLike,
    wrench: ArrayLike,
    *,
    dt: float,
    spec: FilterSpec | None = None,
    state: BilinearState | None = None,
    bias: bool = False,
) -> tuple[Array, Array, BilinearState]:
    """Causal filtered regressor rows and targets for one chunk of samples.

    Parameters
    ----------
    robot : Robot
    q, dq : array_like, shape (N, robot.n_joints)
        Joint positions and velocities at uniform spacing ``dt``.
    wrench : array_like, shape (N, k)
        Sensor reading on the robot's measured axes (N, N·m).
    dt : float
        Sample spacing, s.
    spec : FirstOrder or Butterworth, optional
        Default ``FirstOrder()``.
    state : BilinearState, optional
        State returned by the previous chunk; None starts at rest at the first sample
        (steady state of every filter for its first input value).
    bias : bool
        Append k columns for a constant sensor bias (a constant passes ``L`` unchanged).

    Returns
    -------
    rows : ndarray, shape (N, k, p) or (N, k, p + k)
        ``L[G] - (sL)[H]`` on the measured axes.
    target : ndarray, shape (N, k)
        ``L[F]``.
    state : BilinearState
    """
    spec = spec or FirstOrder()
    q, dq = joint_arrays(robot, q, dq)
    f = np.ascontiguousarray(wrench, dtype=np.float64)
    k = len(robot.sensor.axes)
    if f.ndim != 2 or f.shape != (q.shape[0], k):
        raise InputError(
            f"wrench must have shape (N, {k}) for axes {robot.sensor.axes} with N = {q.shape[0]}, "
            f"got {f.shape!r}"
        )
    if not np.all(np.isfinite(f)):
        raise InputError("wrench has non-finite values")
    n = q.shape[0]
    p = robot.n_params
    g_root, h_root = gravity_and_momentum(robot, q, dq)
    g = sensor_rows(robot, g_root).reshape(n, k * p)
    h = sensor_rows(robot, h_root).reshape(n, k * p)
    pair = design(spec, dt)
    if n == 0:
        empty = np.zeros((0, k, p + (k if bias else 0)))
        return (
            empty,
            np.zeros((0, k)),
            state
            or BilinearState(
                np.zeros((len(pair.sos_l), 2, k)),
                np.zeros((len(pair.sos_l), 2, k * p)),
                np.zeros((len(pair.sos_sl), 2, k * p)),
                0,
            ),
        )
    if state is None:
        state = BilinearState(
            zi_f=steady_zi(pair.sos_l, f[0]),
            zi_g=steady_zi(pair.sos_l, g[0]),
            zi_h=steady_zi(pair.sos_sl, h[0]),
            n_samples_seen=0,
        )
    elif state.zi_f.shape != (len(pair.sos_l), 2, k) or state.zi_g.shape[2] != k * p:
        raise InputError(
            f"state does not fit this robot and filter: expected zi_f of shape "
            f"{(len(pair.sos_l), 2, k)!r}, got {state.zi_f.shape!r}"
        )
    lf, zf = sosfilt_time_major(pair.sos_l, f, state.zi_f)
    lg, zg = sosfilt_time_major(pair.sos_l, g, state.zi_g)
    slh, zh = sosfilt_time_major(pair.sos_sl, h, state.zi_h)
    rows = (lg - slh).reshape(n, k, p)
    if bias:
        rows = append_bias_columns(rows)
    return rows, lf, BilinearState(zf, zg, zh, state.n_samples_seen + n)


def bilinear_zero_phase_rows(
    robot: Robot,
    q: ArrayLike,
    dq: ArrayLike,
    wrench: ArrayLike,
    *,
    dt: float,
    spec: FilterSpec | None = None,
    bias: bool = False,
) -> tuple[Array, Array]:
    """Zero-phase (forward-backward) filtered rows and targets of a whole segment.

    The forward pass is :func:`bilinear_rows`; the backward pass applies ``L`` to the
    targets and to the rows alike, so the identity ``target = rows @ pi`` is kept. The
    start-up transient of the forward pass remains at the beginning; trim it if the motion
    did not start at rest.

    Returns
    -------
    rows : ndarray, shape (N, k, p) or (N, k, p + k)
    target : ndarray, shape (N, k)
    """
    spec = spec or FirstOrder()
    rows, target, _ = bilinear_rows(robot, q, dq, wrench, dt=dt, spec=spec, bias=False)
    n, k, p = rows.shape
    if n == 0:
        return rows, target
    pair = design(spec, dt)
    rows = backward(pair.sos_l, rows.reshape(n, k * p)).reshape(n, k, p)
    target = backward(pair.sos_l, target)
    if bias:
        rows = append_bias_columns(rows)
    return rows, target
