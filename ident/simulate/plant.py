"""The simulated plant: a :class:`Robot` with true parameters, joint friction and a torque error.

Friction and the motor torque-constant error act between the motor and the link: the torque
that moves the link is ``k_t * tau_cmd - F_v dq - F_c tanh(dq / v_c)``, while the controller
believes it applies ``tau_cmd``. Both are internal to the joints, so the base wrench is the
rigid-body wrench of the motion the links actually make.

The plant's dynamics are those of :mod:`ident.dynamics` (the simulator calls the same
per-sample kernels of :mod:`ident._kernels.dynamics` from its compiled loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.arrays import per_entry
from ident.errors import InputError
from ident.robot import Robot, nominal_or_raise
from ident.simulate._loop import PlantSpec


@dataclass(frozen=True, eq=False)
class Plant:
    """A robot as simulated: true parameters and joint-level non-idealities.

    Parameters
    ----------
    robot : Robot
    pi : array_like, shape (robot.n_params,), optional
        True standard parameters (default: ``robot.nominal``).
    viscous : float or array_like, shape (n,)
        Viscous friction F_v, N·m·s/rad (N·s/m for prismatic joints).
    coulomb : float or array_like, shape (n,)
        Coulomb friction F_c, N·m (N).
    coulomb_velocity : float
        Smoothing velocity v_c of ``tanh(dq / v_c)``, rad/s; keeps the dynamics smooth so the
        integrator stays accurate through velocity reversals.
    torque_constant : float or array_like, shape (n,)
        Ratio ``k_t`` of the torque the motor applies to the torque commanded (1 = exact).
    """

    robot: Robot
    pi: NDArray[np.float64] | None = None
    viscous: NDArray[np.float64] | float = 0.0
    coulomb: NDArray[np.float64] | float = 0.0
    coulomb_velocity: float = 1e-2
    torque_constant: NDArray[np.float64] | float = 1.0

    def __post_init__(self) -> None:
        n = self.robot.n_joints
        pi = nominal_or_raise(self.robot) if self.pi is None else self.pi
        pi = np.asarray(pi, dtype=float)
        if pi.shape != (self.robot.n_params,) or not np.all(np.isfinite(pi)):
            raise InputError(
                f"pi must be finite with shape ({self.robot.n_params},), got {pi.shape!r}"
            )
        pi = pi.copy()
        pi.setflags(write=False)
        object.__setattr__(self, "pi", pi)
        for name, what in (
            ("viscous", "viscous friction"),
            ("coulomb", "Coulomb friction"),
            ("torque_constant", "torque constant"),
        ):
            values = per_entry(getattr(self, name), n, what)
            values.setflags(write=False)
            object.__setattr__(self, name, values)
        if not self.coulomb_velocity > 0:
            raise InputError(f"coulomb_velocity must be > 0 rad/s, got {self.coulomb_velocity!r}")
        if np.any(self.viscous < 0) or np.any(self.coulomb < 0):
            raise InputError("friction coefficients must be >= 0")

    def kernel_spec(self) -> PlantSpec:
        """The joint-level non-idealities as the compiled loop takes them."""
        return PlantSpec(
            np.ascontiguousarray(self.torque_constant),
            np.ascontiguousarray(self.viscous),
            np.ascontiguousarray(self.coulomb),
            float(self.coulomb_velocity),
        )

    @property
    def has_friction(self) -> bool:
        return bool(np.any(self.viscous) or np.any(self.coulomb))

    def applied_torque(self, tau_cmd: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """Torque that reaches the links, ``k_t tau_cmd - F_v dq - F_c tanh(dq / v_c)``, (N, n)."""
        tau_cmd = np.asarray(tau_cmd, dtype=float)
        dq = np.asarray(dq, dtype=float)
        return (
            self.torque_constant * tau_cmd
            - self.viscous * dq
            - self.coulomb * np.tanh(dq / self.coulomb_velocity)
        )
