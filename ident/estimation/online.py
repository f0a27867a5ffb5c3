"""Recursive estimator classes with scikit-learn's contract, over :mod:`.recursive`'s steps.

:class:`GradientLaw` (the paper's Eq. 6/10), :class:`RecursiveLeastSquares` and
:class:`KalmanFilter` keep a frozen :class:`~ident.estimation.recursive.RecursiveState` and
advance it with the pure step functions; ``partial_fit`` on chunks equals one pass.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError
from ident.estimation.base import Estimator
from ident.estimation.recursive import (
    RecursiveState,
    _as_matrix,
    gradient_step,
    initial_state,
    kalman_step,
    rls_step,
)

Array = NDArray[np.float64]


class _Recursive(Estimator):
    learned_attributes = (
        "coef_",
        "covariance_",
        "std_",
        "state_",
        "path_",
        "path_samples_",
        "innovation_",
        "residual_rms_",
        "n_samples_seen_",
    )

    def _init_state(self, n_groups: int, n_params: int, n_unknown: int) -> None:
        unknown_idx = self._state["known"][2]
        init = None if self.initial is None else np.asarray(self.initial, dtype=float)
        if init is not None and init.shape != (n_params,):
            raise InputError(f"initial must have shape ({n_params},), got {init.shape!r}")
        cov = self._initial_covariance(n_params)
        if cov is not None:
            cov = _as_matrix(cov, n_params, "initial_covariance")[np.ix_(unknown_idx, unknown_idx)]
            if cov.size and not np.linalg.eigvalsh(cov)[0] > 0:  # P0 = 0: "known to be 0"
                raise InputError(
                    "initial_covariance must be positive definite (the prior variance of the "
                    f"unknown parameters), got {self.initial_covariance!r}"[:200]
                )
        self._rstate = initial_state(
            n_unknown,
            n_groups,
            coef=None if init is None else init[unknown_idx],
            covariance=cov,
        )
        self._paths: list[Array] = []

    def _initial_covariance(self, n_params: int):
        return None

    def _partial_fit(self, A: Array, y: Array) -> None:
        self._rstate, path = self._step(self._rstate, A, y)
        if path.size:
            self._paths.append(path)

    @property
    def state_(self) -> RecursiveState:
        """The frozen state (unknown columns only)."""
        self._check_fitted()
        return self._rstate

    @property
    def coef_(self) -> Array:
        """Current estimate, shape (p,); known columns hold their values."""
        self._check_fitted()
        return self._full_coef(self._rstate.coef)

    @property
    def covariance_(self) -> Array | None:
        """Covariance of ``coef_`` (p, p), or None for the gradient law."""
        self._check_fitted()
        if self._rstate.covariance is None:
            return None
        return self._full_cov(self._rstate.covariance)

    @property
    def std_(self) -> Array | None:
        cov = self.covariance_
        return None if cov is None else np.sqrt(np.clip(np.diag(cov), 0.0, None))

    @property
    def path_(self) -> Array:
        """Recorded estimates, shape (n_recorded, p) (``record_every`` > 0)."""
        self._check_fitted()
        p = self._state["n_params"]
        if not self._paths:
            return np.zeros((0, p))
        path_u = np.concatenate(self._paths)
        known_idx, known_val, unknown_idx = self._state["known"]
        out = np.empty((path_u.shape[0], p))
        out[:, known_idx] = known_val
        out[:, unknown_idx] = path_u
        return out

    @property
    def path_samples_(self) -> NDArray[np.int64]:
        """Sample count (1-based) at which each row of ``path_`` was recorded."""
        n = self.path_.shape[0]
        return (np.arange(n, dtype=np.int64) + 1) * max(int(self.record_every), 1)

    @property
    def innovation_(self) -> Array:
        """Prior residual ``y - A coef`` of each group at the last sample, shape (g,)."""
        self._check_fitted()
        return np.asarray(self._rstate.innovation)

    @property
    def residual_rms_(self) -> Array:
        """RMS of the prior residuals over all samples, per group, shape (g,)."""
        self._check_fitted()
        return np.sqrt(self._rstate.sum_sq_innovation / max(self._rstate.n_samples, 1))


class GradientLaw(_Recursive):
    """The paper's gradient law, Eq. 6 (Eq. 10 with ``known``), sample by sample.

    Parameters
    ----------
    gain : array_like, shape (p,) or (p, p)
        ``Gamma^-1``, e.g. ``[12, 3, 10, 3, 55, 15]`` (the paper's Section VI-A).
    dt : float
        Sample spacing, s.
    discretization : {"midpoint", "exact", "implicit", "euler"}
        See :func:`gradient_step`.
    initial : array_like, shape (p,), optional
        Initial estimate (the paper starts from zero).
    known : mapping of int to float, optional
        Known columns (Eq. 10).
    record_every : int
        Record the estimate every this many samples into ``path_``.

    Attributes
    ----------
    coef_ : ndarray, shape (p,)
    covariance_ : None
    path_ : ndarray, shape (n_recorded, p)
    path_samples_ : ndarray of int
    innovation_ : ndarray, shape (g,)
    residual_rms_ : ndarray, shape (g,)
    state_ : RecursiveState
    n_samples_seen_ : int
    """

    def __init__(
        self,
        *,
        gain: ArrayLike = 1.0,
        dt: float = 1e-3,
        discretization: str = "midpoint",
        initial: ArrayLike | None = None,
        known: Mapping[int, float] | None = None,
        record_every: int = 0,
    ) -> None:
        self.gain = gain
        self.dt = dt
        self.discretization = discretization
        self.initial = initial
        self.known = known
        self.record_every = record_every

    def _step(self, state, A, y):
        p = self._state["n_params"]
        unknown = self._state["known"][2]
        gain = _as_matrix(self.gain, p, "gain")[np.ix_(unknown, unknown)]
        return gradient_step(
            state,
            A,
            y,
            gain=gain,
            dt=self.dt,
            discretization=self.discretization,
            record_every=self.record_every,
        )


class RecursiveLeastSquares(_Recursive):
    """Recursive least squares with forgetting and bounded covariance.

    Parameters
    ----------
    forgetting : float
        ``lambda`` in (0, 1] (1: no forgetting, converges to the batch solution).
    noise_var : float or array_like, shape (g,)
        Measurement noise variance per group.
    initial_covariance : float or array_like
        ``P_0``; large means an uninformative start (default 1e6).
    max_trace : float, optional
        Bound on ``trace(P)``.
    update : {"joseph", "standard"}
        Covariance update form (see :func:`rls_step`).
    initial : array_like, shape (p,), optional
    known : mapping of int to float, optional
    record_every : int

    Attributes
    ----------
    coef_, covariance_, std_, path_, path_samples_, innovation_, residual_rms_, state_,
    n_samples_seen_ : see :class:`GradientLaw`; ``covariance_`` is ``P`` (p, p).
    """

    def __init__(
        self,
        *,
        forgetting: float = 1.0,
        noise_var: ArrayLike | float = 1.0,
        initial_covariance: ArrayLike | float = 1e6,
        max_trace: float | None = None,
        update: str = "joseph",
        initial: ArrayLike | None = None,
        known: Mapping[int, float] | None = None,
        record_every: int = 0,
    ) -> None:
        self.forgetting = forgetting
        self.noise_var = noise_var
        self.initial_covariance = initial_covariance
        self.max_trace = max_trace
        self.update = update
        self.initial = initial
        self.known = known
        self.record_every = record_every

    def _initial_covariance(self, n_params):
        return self.initial_covariance

    def _step(self, state, A, y):
        return rls_step(
            state,
            A,
            y,
            noise_var=self.noise_var,
            forgetting=self.forgetting,
            max_trace=self.max_trace,
            update=self.update,
            record_every=self.record_every,
        )


class KalmanFilter(_Recursive):
    """Kalman filter on a random-walk parameter model.

    Parameters
    ----------
    process_noise : float or array_like of shape (p,) or (p, p)
        ``Q`` per sample (parameter units²); 0 for constant parameters.
    noise_var : float or array_like, shape (g,)
        Measurement noise variance per group.
    initial_covariance : float or array_like
        ``P_0`` (default 1e6).
    update : {"joseph", "standard"}
    initial : array_like, shape (p,), optional
    known : mapping of int to float, optional
    record_every : int

    Attributes
    ----------
    See :class:`RecursiveLeastSquares`.
    """

    def __init__(
        self,
        *,
        process_noise: ArrayLike | float = 0.0,
        noise_var: ArrayLike | float = 1.0,
        initial_covariance: ArrayLike | float = 1e6,
        update: str = "joseph",
        initial: ArrayLike | None = None,
        known: Mapping[int, float] | None = None,
        record_every: int = 0,
    ) -> None:
        self.process_noise = process_noise
        self.noise_var = noise_var
        self.initial_covariance = initial_covariance
        self.update = update
        self.initial = initial
        self.known = known
        self.record_every = record_every

    def _initial_covariance(self, n_params):
        return self.initial_covariance

    def _step(self, state, A, y):
        p = self._state["n_params"]
        unknown = self._state["known"][2]
        q = _as_matrix(self.process_noise, p, "process_noise")[np.ix_(unknown, unknown)]
        return kalman_step(
            state,
            A,
            y,
            noise_var=self.noise_var,
            process_noise=q,
            update=self.update,
            record_every=self.record_every,
        )
