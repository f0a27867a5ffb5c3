"""Recursive estimators: the paper's gradient law, RLS with forgetting, a Kalman filter.

Each estimator exists twice: as a pure step function on a frozen state,
``step(state, A_chunk, y_chunk, ...) -> (state, path)`` (what the service keeps per
connection), and as an estimator class with the scikit-learn contract (``fit``/``partial_fit``,
``coef_``) that calls it. The per-sample loops are compiled (:mod:`._recursive_kernels`,
imported with numba at the first step, not with this module), so a chunk costs no Python per
sample; feeding a log in any chunking gives bit-for-bit the result of one pass.

- :func:`gradient_step` -- Eq. 6 (Eq. 10 with known parameters), ``dbeta/dt = -Gamma^-1 W^T
  eps`` with ``eps = W beta - F``, integrated exactly over each sample interval for
  signals held constant (zero-order hold), so the fast rates of ``Gamma^-1 W^T W`` (thousands
  of 1/s in the paper's Section VI-A) cannot make it unstable.
- :func:`rls_step` -- recursive least squares with forgetting factor ``lambda``
  (``P <- P / lambda`` per sample) and a bound on ``trace(P)`` against covariance wind-up when
  the excitation stops.
- :func:`kalman_step` -- Kalman filter on the random-walk model ``beta_{t+1} = beta_t + w``,
  ``Var w = Q``; ``y_t = A_t beta_t + v``, ``Var v = diag(noise_var)``.

RLS and the Kalman filter process the rows of a sample one at a time (the noise is
independent between axes) with the Joseph-form covariance update, which keeps the covariance
symmetric positive semidefinite under rounding; no matrix is ever inverted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident._kernels.jit import readonly
from ident.errors import InputError
from ident.estimation.accumulate import check_rows

Array = NDArray[np.float64]
DISCRETIZATIONS: dict[str, int] = {"exact": 0, "implicit": 1, "euler": 2, "midpoint": 3}


@dataclass(frozen=True, eq=False)
class RecursiveState:
    """State of a recursive estimator between chunks (read-only arrays).

    Attributes
    ----------
    coef : ndarray, shape (p,)
        Current estimate.
    covariance : ndarray, shape (p, p) or None
        RLS/Kalman covariance (None for the gradient law).
    n_samples : int
        Samples processed.
    innovation : ndarray, shape (g,)
        Prior residual ``y - A coef`` of every row group at the last sample.
    sum_sq_innovation : ndarray, shape (g,)
        Running sum of squared prior residuals per group.
    last_rows : ndarray, shape (g, p + 1) or None
        The last sample's ``[A | y]`` (the gradient law's midpoint discretization).
    """

    coef: Array
    covariance: Array | None
    n_samples: int
    innovation: Array
    sum_sq_innovation: Array
    last_rows: Array | None = None


def initial_state(
    n_params: int,
    n_groups: int,
    *,
    coef: ArrayLike | None = None,
    covariance: ArrayLike | float | None = None,
) -> RecursiveState:
    """A state before any sample.

    Parameters
    ----------
    n_params, n_groups : int
    coef : array_like, shape (p,), optional
        Initial estimate (default zeros).
    covariance : float or array_like of shape (p,) or (p, p), optional
        Initial covariance: a scalar times identity, a diagonal, or a full matrix; None for
        the gradient law.
    """
    c = np.zeros(n_params) if coef is None else np.array(coef, dtype=float)
    if c.shape != (n_params,) or not np.all(np.isfinite(c)):
        raise InputError(f"initial coef must be {n_params} finite numbers, got shape {c.shape!r}")
    cov = None if covariance is None else _as_matrix(covariance, n_params, "initial covariance")
    return _freeze(c, cov, 0, np.zeros(n_groups), np.zeros(n_groups))


def _kernels() -> ModuleType:
    """The compiled per-sample loops, imported at the first step (numba is not needed before)."""
    from ident.estimation import _recursive_kernels

    return _recursive_kernels


def _freeze(coef, cov, n, innov, ssq, last=None) -> RecursiveState:
    for arr in (coef, cov, innov, ssq, last):
        if arr is not None:
            arr.setflags(write=False)
    return RecursiveState(coef, cov, int(n), innov, ssq, last)


def _numbers(value: ArrayLike | float, what: str) -> Array:
    """``value`` as a float array; :class:`InputError` for what is not numbers (a string)."""
    if isinstance(value, str | bytes) or (
        isinstance(value, Sequence) and any(isinstance(v, str | bytes) for v in value)
    ):
        raise InputError(f"{what} must be numbers, got {value!r}"[:200])
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be numbers, got {value!r}"[:200]) from None


def _number(value: float | None, what: str) -> float | None:
    """``value`` as a float (None stays None); :class:`InputError` for a non-number."""
    if value is None:
        return None
    if isinstance(value, str | bytes):
        raise InputError(f"{what} must be a number, got {value!r}"[:200])
    arr = _numbers(value, what)
    if arr.ndim != 0:
        raise InputError(f"{what} must be one number, got {value!r}"[:200])
    return float(arr)


def _as_matrix(value: ArrayLike | float, p: int, what: str, *, psd: bool = True) -> Array:
    arr = _numbers(value, what)
    if arr.ndim == 0:
        out = float(arr) * np.eye(p)
    elif arr.shape == (p,):
        out = np.diag(arr)
    elif arr.shape == (p, p):
        out = 0.5 * (arr + arr.T)
    else:
        raise InputError(f"{what} must be a scalar, shape ({p},) or ({p}, {p}), got {arr.shape!r}")
    if not np.all(np.isfinite(out)):
        raise InputError(f"{what} must be finite")
    if psd and np.linalg.eigvalsh(out)[0] < -1e-12 * max(1.0, np.abs(out).max()):
        raise InputError(f"{what} must be positive semidefinite")
    return np.ascontiguousarray(out)


UPDATES: tuple[str, ...] = ("joseph", "standard")


def _joseph(update: str) -> bool:
    if update not in UPDATES:
        raise InputError(f"update must be one of {UPDATES}, got {update!r}")
    return update == "joseph"


def _as_noise(noise_var: ArrayLike | float, g: int) -> Array:
    arr = _numbers(noise_var, "noise_var")
    try:
        arr = np.broadcast_to(arr, (g,)).copy()
    except ValueError:
        raise InputError(f"noise_var must be {g} positive numbers, got {noise_var!r}") from None
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"noise_var must be {g} positive numbers, got {noise_var!r}")
    return arr


def _prepare(state: RecursiveState, A: ArrayLike, y: ArrayLike, every: int):
    A, y = check_rows(A, y, state.innovation.size, state.coef.size)
    # read-only C views, whatever the caller's flags: one numba type, the one ident compile
    # prepared (a writeable and a read-only A would be compiled twice)
    A = readonly(np.ascontiguousarray(A))
    y = readonly(np.ascontiguousarray(y))
    n = A.shape[0]
    if every < 0:
        raise InputError(f"record_every must be >= 0, got {every}")
    n_rec = 0 if every == 0 else (state.n_samples + n) // every - state.n_samples // every
    path = np.empty((n_rec, state.coef.size))
    innov = np.empty_like(y)
    return A, y, innov, path


def _finish_step(state, coef, cov, A, innov, path, last_rows=None):
    n = A.shape[0]
    last = innov[-1].copy() if n else state.innovation.copy()
    ssq = state.sum_sq_innovation + np.sum(innov**2, axis=0)
    return _freeze(coef, cov, state.n_samples + n, last, ssq, last_rows), path


def gradient_step(
    state: RecursiveState,
    A: ArrayLike,
    y: ArrayLike,
    *,
    gain: ArrayLike,
    dt: float,
    discretization: str = "midpoint",
    record_every: int = 0,
) -> tuple[RecursiveState, Array]:
    """Advance the gradient law (Eq. 6/10) over a chunk of samples.

    Parameters
    ----------
    state : RecursiveState
    A : array_like, shape (N, g, p)
        Regressor rows ``W`` of each sample.
    y : array_like, shape (N, g)
        Measured wrench ``F``.
    gain : array_like, shape (p,) or (p, p)
        ``Gamma^-1`` (the paper's Section VI-A: ``diag(12, 3, 10, 3, 55, 15)``), units of
        parameter² per (measurement² s).
    dt : float
        Sample spacing, s.
    discretization : {"midpoint", "exact", "implicit", "euler"}
        Exact integration with ``W``, ``F`` averaged over each sample interval (default,
        second order: the estimate after sample k is the one at ``t_k``), with ``W``, ``F``
        held from each sample (zero-order hold, first order), backward Euler, or forward Euler.
    record_every : int
        Record the estimate every this many samples (0: never).

    Returns
    -------
    state : RecursiveState
    path : ndarray, shape (n_recorded, p)
    """
    if discretization not in DISCRETIZATIONS:
        raise InputError(
            f"discretization must be one of {tuple(DISCRETIZATIONS)}, got {discretization!r}"
        )
    dt = _number(dt, "dt")
    if not np.isfinite(dt) or dt <= 0:
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    p = state.coef.size
    g = _as_matrix(gain, p, "gain")
    A, y, innov, path = _prepare(state, A, y, record_every)
    coef = state.coef.copy()
    n_groups = y.shape[1]
    if state.last_rows is not None:
        prev_a = state.last_rows[:, :p].copy()
        prev_y = state.last_rows[:, p].copy()
        has_prev = np.ones(1, dtype=np.int64)
    else:
        prev_a, prev_y = np.zeros((n_groups, p)), np.zeros(n_groups)
        has_prev = np.zeros(1, dtype=np.int64)
    _kernels().gradient_chunk(
        coef, g, A, y, float(dt), DISCRETIZATIONS[discretization], innov, path,
        state.n_samples, record_every, prev_a, prev_y, has_prev,
    )  # fmt: skip
    last = np.column_stack([prev_a, prev_y]) if has_prev[0] else None
    return _finish_step(state, coef, None, A, innov, path, last)


def rls_step(
    state: RecursiveState,
    A: ArrayLike,
    y: ArrayLike,
    *,
    noise_var: ArrayLike | float = 1.0,
    forgetting: float = 1.0,
    max_trace: float | None = None,
    update: str = "joseph",
    record_every: int = 0,
) -> tuple[RecursiveState, Array]:
    """Advance recursive least squares over a chunk.

    Parameters
    ----------
    state : RecursiveState
        Must carry a covariance.
    A, y : see :func:`gradient_step`
    noise_var : float or array_like, shape (g,)
        Measurement noise variance of each row group (units of y²); relative values weight
        the groups, absolute values make ``covariance`` the estimate's covariance.
    forgetting : float
        ``lambda`` in (0, 1]; the memory is about ``1 / (1 - lambda)`` samples.
    max_trace : float, optional
        Upper bound on ``trace(P)`` (rescaled when exceeded), against wind-up.
    update : {"joseph", "standard"}
        Covariance update: Joseph form (default, robust) or ``P - u u^T / s`` (about twice
        as fast).
    record_every : int
    """
    if state.covariance is None:
        raise InputError("rls_step needs a state with a covariance (initial_state(covariance=...))")
    forgetting = _number(forgetting, "forgetting")
    max_trace = _number(max_trace, "max_trace")
    if not 0.0 < forgetting <= 1.0:  # NaN too
        raise InputError(f"forgetting must be in (0, 1], got {forgetting!r}")
    if max_trace is not None and not max_trace > 0:
        raise InputError(f"max_trace must be > 0, got {max_trace!r}")
    A, y, innov, path = _prepare(state, A, y, record_every)
    coef = state.coef.copy()
    cov = state.covariance.copy()
    r = _as_noise(noise_var, y.shape[1])
    _kernels().rls_chunk(
        coef, cov, A, y, r, float(forgetting), float(max_trace or 0.0), _joseph(update),
        innov, path, state.n_samples, record_every,
    )  # fmt: skip
    return _finish_step(state, coef, cov, A, innov, path)


def kalman_step(
    state: RecursiveState,
    A: ArrayLike,
    y: ArrayLike,
    *,
    noise_var: ArrayLike | float = 1.0,
    process_noise: ArrayLike | float = 0.0,
    update: str = "joseph",
    record_every: int = 0,
) -> tuple[RecursiveState, Array]:
    """Advance the random-walk Kalman filter over a chunk.

    Parameters
    ----------
    state : RecursiveState
        Must carry a covariance.
    A, y : see :func:`gradient_step`
    noise_var : float or array_like, shape (g,)
        Measurement noise variance per group.
    process_noise : float or array_like of shape (p,) or (p, p)
        ``Q``, the parameter drift variance per sample (0: constant parameters, where the
        filter equals RLS without forgetting).
    update : {"joseph", "standard"}
        See :func:`rls_step`.
    record_every : int
    """
    if state.covariance is None:
        raise InputError("kalman_step needs a state with a covariance")
    p = state.coef.size
    q = _as_matrix(process_noise, p, "process_noise")
    A, y, innov, path = _prepare(state, A, y, record_every)
    coef = state.coef.copy()
    cov = state.covariance.copy()
    r = _as_noise(noise_var, y.shape[1])
    _kernels().kalman_chunk(
        coef, cov, A, y, r, q, _joseph(update), innov, path, state.n_samples, record_every
    )  # fmt: skip
    return _finish_step(state, coef, cov, A, innov, path)


__all__: Sequence[str] = (
    "RecursiveState",
    "gradient_step",
    "initial_state",
    "kalman_step",
    "rls_step",
)
