"""Rest-to-rest Fourier series: the free coefficients of an excitation and their linear maps.

Per joint ``i``, with ``L`` harmonics of the fundamental ``omega_f = 2 pi / period``
(``w_l = l omega_f``), the series of :class:`ident.trajectory.FourierTrajectory` written about
its start posture ``s_i = q_i(0)``::

    q_i(t)   = s_i + sum_l [a_il sin(w_l t) - b_il (cos(w_l t) - 1)] / w_l
    dq_i(t)  = sum_l  a_il cos(w_l t) + b_il sin(w_l t)
    ddq_i(t) = sum_l  w_l [-a_il sin(w_l t) + b_il cos(w_l t)]

It starts at rest when ``sum_l a_il = 0`` (``dq(0) = 0``) and ``sum_l l b_il = 0``
(``ddq(0) = 0``); being periodic, it then also ends at rest at ``q(0)`` after any whole number
of periods. The two conditions are built in: ``[a_i; b_i] = N z_i`` with ``N`` an orthonormal
basis of their null space, so the ``2 L - 2`` free coefficients ``z_i`` of every joint move
freely, and ``q, dq, ddq`` on a time grid are linear in ``z`` and ``s``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ident.errors import TrajectoryError
from ident.trajectory import FourierTrajectory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class GridMaps:
    """Linear maps from the free coefficients of one joint to its motion on a time grid.

    ``q_i = s_i + position @ z_i``, ``dq_i = velocity @ z_i``, ``ddq_i = acceleration @ z_i``.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Grid times, s.
    position, velocity, acceleration : ndarray, shape (M, 2 L - 2)
        In rad (or m), rad/s and rad/s² per unit of the free coefficients (rad/s).
    """

    t: Array
    position: Array
    velocity: Array
    acceleration: Array

    def motion(self, z: Array, start: Array) -> tuple[Array, Array, Array]:
        """``(q, dq, ddq)``, each (M, n), of coefficients ``z`` (n, 2 L - 2) and ``start`` (n,)."""
        return (
            start + self.position @ z.T,
            self.velocity @ z.T,
            self.acceleration @ z.T,
        )


@dataclass(frozen=True)
class RestToRestFourier:
    """The rest-to-rest Fourier family of a given period and number of harmonics.

    Parameters
    ----------
    period : float
        Fundamental period, s, > 0.
    harmonics : int
        Number of harmonics L, >= 2 (one harmonic cannot start at rest and move).
    """

    period: float
    harmonics: int

    def __post_init__(self) -> None:
        if not self.period > 0 or not np.isfinite(self.period):
            raise TrajectoryError(f"period must be a finite number > 0 s, got {self.period!r}")
        if int(self.harmonics) != self.harmonics or self.harmonics < 2:
            raise TrajectoryError(f"harmonics must be an integer >= 2, got {self.harmonics!r}")

    @property
    def omega_f(self) -> float:
        """Fundamental angular frequency, rad/s."""
        return 2 * np.pi / self.period

    @cached_property
    def frequencies(self) -> Array:
        """``w_l = l omega_f``, rad/s, shape (L,)."""
        return self.omega_f * np.arange(1, self.harmonics + 1)

    @property
    def n_free(self) -> int:
        """Free coefficients per joint, ``2 L - 2``."""
        return 2 * self.harmonics - 2

    @cached_property
    def null_space(self) -> Array:
        """``N``, shape (2 L, 2 L - 2): ``[a; b] = N z`` satisfies both rest conditions."""
        ell = np.arange(1, self.harmonics + 1, dtype=float)
        na = scipy.linalg.null_space(np.ones((1, self.harmonics)))
        nb = scipy.linalg.null_space(ell[None, :])
        return scipy.linalg.block_diag(na, nb)

    def grid_maps(self, t: ArrayLike) -> GridMaps:
        """The linear maps of :class:`GridMaps` on the times ``t`` (M,), s."""
        t = np.asarray(t, dtype=float)
        w = self.frequencies
        wt = np.outer(t, w)
        sin, cos = np.sin(wt), np.cos(wt)
        n = self.null_space
        return GridMaps(
            t=t,
            position=np.hstack([sin / w, -(cos - 1.0) / w]) @ n,
            velocity=np.hstack([cos, sin]) @ n,
            acceleration=np.hstack([-w * sin, w * cos]) @ n,
        )

    def grid(self, samples: int) -> Array:
        """``samples`` equally spaced times over one period, end excluded, s."""
        return np.arange(samples) * (self.period / samples)

    def trajectory(self, z: ArrayLike, start: ArrayLike, duration: float) -> FourierTrajectory:
        """The :class:`FourierTrajectory` of coefficients ``z`` (n, 2 L - 2) and ``start`` (n,)."""
        z = np.asarray(z, dtype=float)
        start = np.asarray(start, dtype=float)
        ab = z @ self.null_space.T
        a, b = ab[:, : self.harmonics], ab[:, self.harmonics :]
        q0 = start + b @ (1.0 / self.frequencies)
        return FourierTrajectory(self.omega_f, a, b, q0, duration=duration)

    def free_coefficients(self, trajectory: FourierTrajectory) -> tuple[Array, Array]:
        """``(z, start)`` of a rest-to-rest :class:`FourierTrajectory` of this family.

        Raises
        ------
        TrajectoryError
            If its period or number of harmonics differ, or it does not start at rest.
        """
        if trajectory.a.shape[1] != self.harmonics or not np.isclose(
            trajectory.omega_f, self.omega_f, rtol=1e-12
        ):
            raise TrajectoryError(
                f"trajectory has {trajectory.a.shape[1]} harmonics of {trajectory.omega_f} rad/s; "
                f"expected {self.harmonics} of {self.omega_f} rad/s"
            )
        ab = np.hstack([trajectory.a, trajectory.b])
        z = ab @ self.null_space
        if not np.allclose(z @ self.null_space.T, ab, rtol=0, atol=1e-12 * (1 + abs(ab).max())):
            raise TrajectoryError("trajectory does not start at rest (dq(0) or ddq(0) is not 0)")
        start = trajectory.q0 - trajectory.b @ (1.0 / self.frequencies)
        return z, start
