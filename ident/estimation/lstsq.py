"""Batch least squares from an accumulated R factor: OLS, two-step WLS, diagnostics.

The estimate solves ``min_x sum_g w_g ||A_g x - y_g||^2`` over row groups g (the measured wrench
axes, or joint torques), accumulated in constant memory (:mod:`ident.estimation.accumulate`).

- **OLS**: all groups weighted equally. ``cov = kappa * s^2 (A^T A)^-1`` with
  ``s^2 = rss / (N_rows - rank)``.
- **WLS** (two-step, Gautier): an OLS fit gives each group's noise variance from its residuals,
  ``sigma_g^2 = rss_g / (n_g - rank * n_g / N_rows)``; the second fit weights each group by
  ``1 / sigma_g^2``; ``cov = kappa * s_w^2 (A^T W A)^-1`` with ``s_w^2`` its weighted residual
  variance (close to 1). Known noise levels (``noise_std``) skip the first step.
- ``kappa`` (``variance_inflation``) corrects for noise that is correlated in time, e.g. after the
  low-pass filter of the acceleration-free regressor: for slowly varying regressors the
  estimate's variance is the white-noise formula times the sum of the noise autocorrelation
  over all lags (:meth:`ident.identification.RowSpec.noise_inflation` computes it from the filter).

Rank and excitation are judged on the column-scaled factor (each column divided by its norm),
so that units do not matter: a scaled singular value below ``rcond`` times the largest makes the
problem rank deficient (:class:`~ident.errors.NotExcitedError`, naming the directions of the
parameters that the data do not determine); below ``weak_rcond`` it is identifiable but weakly
excited (a :class:`~ident.errors.PoorExcitationWarning` and a diagnostics entry).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.blas import one_blas_thread
from ident.errors import InputError, NotExcitedError, PoorExcitationWarning
from ident.estimation.accumulate import Accumulation, accumulate, empty
from ident.estimation.base import BatchEstimator

WEIGHTINGS: tuple[str, ...] = ("ols", "wls")


@dataclass(frozen=True, eq=False)
class Solution:
    """A least-squares solution on a square factor and its statistics.

    Attributes
    ----------
    coef : ndarray, shape (p,)
    covariance : ndarray, shape (p, p)
        ``kappa * s^2 (R^T R)^-1``.
    rank : int
    condition_number : float
        2-norm condition number of the (weighted) regressor.
    scaled_condition_number : float
        Condition number after scaling every column to unit norm (what rank is judged on).
    singular_values : ndarray, shape (p,)
        Of the column-scaled regressor, descending.
    sigma2 : float
        Residual variance ``rss / dof`` (times ``kappa``).
    rss : float
        Residual sum of squares at ``coef``.
    dof : int
        Degrees of freedom ``N_rows - rank``.
    weak : tuple of str
        Weakly excited directions (see the module docstring), as readable combinations.
    """

    coef: NDArray[np.float64]
    covariance: NDArray[np.float64]
    rank: int
    condition_number: float
    scaled_condition_number: float
    singular_values: NDArray[np.float64]
    sigma2: float
    rss: float
    dof: int
    weak: tuple[str, ...] = field(default_factory=tuple)


def solve_factor(
    R: ArrayLike,
    z: ArrayLike,
    rss: float,
    n_rows: int,
    *,
    rcond: float = 1e-10,
    weak_rcond: float = 1e-6,
    variance_inflation: float = 1.0,
    names: Sequence[str] | None = None,
) -> Solution:
    """Solve ``min ||R x - z||^2`` (plus the constant ``rss``) with statistics.

    Parameters
    ----------
    R : array_like, shape (p, p)
        Square factor with ``R^T R = A^T A`` (upper triangular or not).
    z : array_like, shape (p,)
    rss : float
        Residual sum of squares not explained by any x (from the accumulation).
    n_rows : int
        Number of data rows behind the factor (for the degrees of freedom).
    rcond : float
        Relative threshold on the column-scaled singular values for the numerical rank.
    weak_rcond : float
        Relative threshold below which a direction is reported as weakly excited.
    variance_inflation : float
        Factor ``kappa`` on the covariance for time-correlated noise (1 for white noise).
    names : sequence of str, optional
        Parameter names for the messages (default ``x1, x2, ...``).

    Raises
    ------
    NotExcitedError
        If the factor is rank deficient; ``unidentifiable`` lists the directions.
    """
    R = np.asarray(R, dtype=float)
    z = np.asarray(z, dtype=float)
    p = R.shape[1]
    names = list(names) if names is not None else [f"x{i + 1}" for i in range(p)]
    if len(names) != p:
        raise InputError(f"names must have {p} entries, got {len(names)}")
    if not np.isfinite(variance_inflation) or variance_inflation <= 0:
        raise InputError(
            f"variance_inflation must be a positive number, got {variance_inflation!r}"
        )
    with one_blas_thread():  # p x p factorizations: one BLAS thread is the fastest
        return _solve(R, z, rss, n_rows, rcond, weak_rcond, variance_inflation, names)


def _solve(
    R: NDArray[np.float64],
    z: NDArray[np.float64],
    rss: float,
    n_rows: int,
    rcond: float,
    weak_rcond: float,
    variance_inflation: float,
    names: list[str],
) -> Solution:
    """The factorizations of :func:`solve_factor` (arguments checked there)."""
    p = R.shape[1]
    norms = np.linalg.norm(R, axis=0)
    zero = norms <= np.finfo(float).tiny
    scale = np.where(zero, 1.0, norms)
    r_scaled = R / scale
    _, s, vt = np.linalg.svd(r_scaled)
    s_max = s[0] if s.size and s[0] > 0 else 1.0
    rank = int(np.sum(s > rcond * s_max)) if s[0] > 0 else 0
    if rank < p or n_rows < p:
        directions = _directions(vt[rank:] if rank < p else vt[-1:], scale, names)
        zero_names = [names[i] for i in np.flatnonzero(zero)]
        detail = zero_names + [d for d in directions if d not in zero_names]
        if n_rows < p:
            msg = f"only {n_rows} rows for {p} parameters"
        else:
            msg = f"the regressor has rank {rank} of {p}"
        raise NotExcitedError(
            f"the data do not excite the parameters: {msg}; not identifiable: "
            + "; ".join(detail[: max(p - rank, 1) + len(zero_names)]),
            rank=rank,
            n_params=p,
            unidentifiable=detail,
        )
    # Solve in scaled coordinates through the SVD-free triangular route when possible (numpy's
    # LAPACK: an LU of the triangle is the triangle, its solve the back substitution; no
    # scipy.linalg to import on the identify path).
    q, r_tri = np.linalg.qr(r_scaled)
    solved = np.linalg.solve(r_tri, np.column_stack([q.T @ z, np.eye(p)]))
    u, r_inv = solved[:, 0], solved[:, 1:]  # r_inv: (R_s)^-1 up to the orthogonal q
    coef = u / scale
    resid = R @ coef - z
    rss_total = float(rss + resid @ resid)
    dof = max(int(n_rows) - p, 1)
    sigma2 = variance_inflation * rss_total / dof
    cov_scaled = r_inv @ r_inv.T
    covariance = sigma2 * cov_scaled / np.outer(scale, scale)
    covariance = 0.5 * (covariance + covariance.T)
    s_raw = np.linalg.svd(R, compute_uv=False)
    cond = float(s_raw[0] / s_raw[-1]) if s_raw[-1] > 0 else float("inf")
    weak_idx = np.flatnonzero(s < weak_rcond * s_max)
    weak = tuple(_directions(vt[weak_idx], scale, names)) if weak_idx.size else ()
    return Solution(
        coef=coef,
        covariance=covariance,
        rank=rank,
        condition_number=cond,
        scaled_condition_number=float(s_max / s[-1]),
        singular_values=s,
        sigma2=sigma2,
        rss=rss_total,
        dof=dof,
        weak=weak,
    )


WEAK_SHOWN = 5
"""How many weakly excited directions a warning or a summary lists (the rest are counted)."""
_TERMS_SHOWN = 4


def weak_lines(directions: Sequence[str], shown: int = WEAK_SHOWN) -> list[str]:
    """One readable line per weakly excited direction, at most ``shown``, the rest counted.

    Parameters
    ----------
    directions : sequence of str
        The directions, as :attr:`Solution.weak` gives them.
    shown : int
        Lines listed before ``"... and N more weakly excited directions"``.
    """
    lines = [f"  {d}" for d in directions[:shown]]
    if len(directions) > shown:
        lines.append(f"  ... and {len(directions) - shown} more weakly excited directions")
    return lines


def _directions(vt: NDArray[np.float64], scale: NDArray[np.float64], names: list[str]) -> list[str]:
    """Readable parameter combinations for right singular vectors (in scaled coordinates)."""
    out = []
    for v in np.atleast_2d(vt):
        d = v / scale  # back to parameter units: moving x along d changes nothing
        k = int(np.argmax(np.abs(d)))
        d = d / d[k]
        terms = [(i, c) for i, c in enumerate(d) if abs(c) >= 1e-3]
        # the largest few terms, in column order: one readable line
        top = sorted(sorted(terms, key=lambda t: -abs(t[1]))[:_TERMS_SHOWN])
        more = len(terms) - len(top)
        terms = top
        text = " ".join(
            (f"{'+' if c > 0 else '-'} " if j else ("" if c > 0 else "-"))
            + (f"{abs(c):.3g}*" if not np.isclose(abs(c), 1.0) else "")
            + names[i]
            for j, (i, c) in enumerate(terms)
        )
        out.append(text + (f" (+ {more} smaller terms)" if more else ""))
    return out


class LeastSquares(BatchEstimator):
    """Batch OLS or two-step WLS over chunks, with diagnostics.

    Parameters
    ----------
    weighting : {"ols", "wls"}
        Equal weights, or per-group weights ``1 / sigma_g^2`` (two-step unless ``noise_std``).
    accumulation : {"qr", "normal"}
        Incremental QR (default, robust) or normal equations (faster, squares the condition).
    known : mapping of int to float, optional
        Known columns and their values (moved to the right-hand side, Eqs. 7-9).
    noise_std : array_like, shape (g,), optional
        Known noise standard deviation of each group (units of y); WLS then weights by
        ``1 / noise_std^2`` in one step.
    rcond : float
        Rank threshold on the column-scaled singular values.
    weak_rcond : float
        Threshold for weakly excited directions (warning).
    variance_inflation : float
        Covariance factor for time-correlated noise (see the module docstring).
    feature_names : sequence of str, optional
        Names of the p columns, used in messages and diagnostics.

    Attributes
    ----------
    coef_ : ndarray, shape (p,)
        Estimates (known columns hold their given values).
    covariance_ : ndarray, shape (p, p)
        Covariance of ``coef_`` (zero rows/columns for known columns).
    std_ : ndarray, shape (p,)
        Standard deviations.
    relative_std_ : ndarray, shape (p,)
        ``100 * std_ / |coef_|`` in %.
    rank_ : int
        Numerical rank of the regressor on the unknown columns.
    condition_number_ : float
        Condition number of the (weighted) regressor on the unknown columns.
    residual_rms_ : ndarray, shape (g,)
        Root-mean-square residual of each group (units of y).
    sigma_ : ndarray, shape (g,)
        Estimated noise standard deviation of each group.
    weights_ : ndarray, shape (g,)
        Group weights of the final fit.
    n_samples_seen_ : int
    accumulation_ : Accumulation
        The constant-memory summary (unknown columns, known contribution removed).
    diagnostics_ : dict
        All of the above as plain numbers, plus weakly excited directions.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> A = rng.normal(size=(500, 2, 3)); x = np.array([1.0, -2.0, 0.5])
    >>> est = LeastSquares().fit(A, A @ x)
    >>> bool(np.allclose(est.coef_, x))
    True
    """

    learned_attributes = (
        "coef_",
        "covariance_",
        "std_",
        "relative_std_",
        "rank_",
        "condition_number_",
        "residual_rms_",
        "sigma_",
        "weights_",
        "n_samples_seen_",
        "accumulation_",
        "diagnostics_",
    )

    def __init__(
        self,
        *,
        weighting: str = "ols",
        accumulation: str = "qr",
        known: Mapping[int, float] | None = None,
        noise_std: ArrayLike | None = None,
        rcond: float = 1e-10,
        weak_rcond: float = 1e-6,
        variance_inflation: float = 1.0,
        feature_names: Sequence[str] | None = None,
    ) -> None:
        self.weighting = weighting
        self.accumulation = accumulation
        self.known = known
        self.noise_std = noise_std
        self.rcond = rcond
        self.weak_rcond = weak_rcond
        self.variance_inflation = variance_inflation
        self.feature_names = feature_names

    # -- the contract's hooks ------------------------------------------------------------------
    def _init_state(self, n_groups: int, n_params: int, n_unknown: int) -> None:
        if self.weighting not in WEIGHTINGS:
            raise InputError(f"weighting must be one of {WEIGHTINGS}, got {self.weighting!r}")
        self._acc = empty(n_unknown, n_groups, kind=self.accumulation)

    def _partial_fit(self, A: NDArray[np.float64], y: NDArray[np.float64]) -> None:
        self._acc = accumulate(self._acc, A, y)
        self._cache = None

    def _finish(self) -> None:
        self._solve()  # surface NotExcitedError at fit time

    def fit_accumulation(self, acc: Accumulation, n_samples: int) -> LeastSquares:
        """Fit from an accumulation of ``[A | y]`` over all p columns, computed elsewhere.

        Known columns are moved to the right-hand side on the factor itself
        (:meth:`Accumulation.transform`), without another pass over the data.
        """
        self.reset()
        self._start(acc.n_groups, acc.n_params)
        known_idx, known_val, unknown_idx = self._state["known"]
        self._acc = known_partition(acc, known_idx, known_val, unknown_idx)
        self._state["n_samples"] = int(n_samples)
        self._fitted = True
        self._finish()
        return self

    # -- solving ---------------------------------------------------------------------------------
    def _names(self) -> list[str]:
        p = self._state["n_params"]
        names = list(self.feature_names) if self.feature_names is not None else None
        if names is None:
            names = [f"x{i + 1}" for i in range(p)]
        if len(names) != p:
            raise InputError(f"feature_names must have {p} entries, got {len(names)}")
        return [names[i] for i in self._state["known"][2]]

    def _solve(self) -> dict[str, Any]:
        self._check_fitted()
        if self._cache is not None:
            return self._cache
        acc = self._acc
        n_groups = acc.n_groups
        names = self._names()
        opts = dict(
            rcond=self.rcond,
            weak_rcond=self.weak_rcond,
            variance_inflation=self.variance_inflation,
            names=names,
        )
        n_rows = acc.n_total
        weights = np.ones(n_groups)
        sol = solve_factor(*acc.factor(), n_rows, **opts)
        group_rss = acc.group_rss(sol.coef)
        share = acc.n_rows / max(n_rows, 1)
        dof_g = np.maximum(acc.n_rows - sol.rank * share, 1.0)
        sigma = np.sqrt(group_rss / dof_g)
        if self.weighting == "wls":
            if self.noise_std is not None:
                std = np.asarray(self.noise_std, dtype=float)
                if std.shape != (n_groups,) or np.any(~np.isfinite(std)) or np.any(std <= 0):
                    raise InputError(
                        f"noise_std must be {n_groups} positive numbers, got {self.noise_std!r}"
                    )
                weights = 1.0 / std**2
            else:
                floor = max(float(sigma.max()) * 1e-6, np.finfo(float).tiny)
                weights = 1.0 / np.maximum(sigma, floor) ** 2
                if not np.any(sigma > 0):
                    weights = np.ones(n_groups)  # noise-free data: nothing to weight
            weights = weights / weights.max()
            sol = solve_factor(*acc.factor(weights), n_rows, **opts)
            group_rss = acc.group_rss(sol.coef)
            if self.noise_std is None:
                sigma = np.sqrt(group_rss / dof_g)
        if sol.weak:
            warnings.warn(
                f"{len(sol.weak)} weakly excited parameter direction(s) (scaled singular value "
                f"below {self.weak_rcond:g} of the largest):\n" + "\n".join(weak_lines(sol.weak)),
                PoorExcitationWarning,
                stacklevel=3,
            )
        coef = self._full_coef(sol.coef)
        cov = self._full_cov(sol.covariance)
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(std == 0, 0.0, 100.0 * std / np.abs(coef))
        residual_rms = np.sqrt(group_rss / np.maximum(acc.n_rows, 1))
        self._cache = {
            "coef_": coef,
            "covariance_": cov,
            "std_": std,
            "relative_std_": rel,
            "rank_": sol.rank,
            "condition_number_": sol.condition_number,
            "residual_rms_": residual_rms,
            "sigma_": sigma,
            "weights_": weights,
            "solution": sol,
        }
        return self._cache

    # -- learned attributes (solved lazily after partial_fit, cached) ----------------------------
    coef_ = property(lambda self: self._solve()["coef_"], doc="Estimates, shape (p,).")
    covariance_ = property(lambda self: self._solve()["covariance_"], doc="Covariance (p, p).")
    std_ = property(lambda self: self._solve()["std_"], doc="Standard deviations, shape (p,).")
    relative_std_ = property(lambda self: self._solve()["relative_std_"], doc="Relative std, %.")
    rank_ = property(lambda self: self._solve()["rank_"], doc="Numerical rank.")
    condition_number_ = property(
        lambda self: self._solve()["condition_number_"], doc="Condition number."
    )
    residual_rms_ = property(lambda self: self._solve()["residual_rms_"], doc="RMS per group.")
    sigma_ = property(lambda self: self._solve()["sigma_"], doc="Noise std per group.")
    weights_ = property(lambda self: self._solve()["weights_"], doc="Group weights.")

    @property
    def accumulation_(self) -> Accumulation:
        """The accumulated summary of the unknown columns."""
        self._check_fitted()
        return self._acc

    @property
    def diagnostics_(self) -> dict[str, Any]:
        """Plain-number diagnostics (JSON-ready)."""
        c = self._solve()
        sol: Solution = c["solution"]
        return {
            "rank": int(sol.rank),
            "n_unknown": int(sol.coef.size),
            "n_rows": int(self._acc.n_total),
            "n_samples": int(self._state["n_samples"]),
            "condition_number": float(sol.condition_number),
            "scaled_condition_number": float(sol.scaled_condition_number),
            "singular_values_scaled": [float(v) for v in sol.singular_values],
            "residual_rms": [float(v) for v in c["residual_rms_"]],
            "sigma": [float(v) for v in c["sigma_"]],
            "weights": [float(v) for v in c["weights_"]],
            "dof": int(sol.dof),
            "variance_inflation": float(self.variance_inflation),
            "weak_directions": list(sol.weak),
        }


def known_partition(
    acc: Accumulation,
    known_idx: NDArray[np.intp],
    known_val: NDArray[np.float64],
    unknown_idx: NDArray[np.intp],
) -> Accumulation:
    """The accumulation of ``[A_u | y - A_k v]`` from that of ``[A | y]`` (Eqs. 7-9)."""
    p = acc.n_params
    if known_idx.size == 0:
        return acc
    T = np.zeros((p + 1, unknown_idx.size + 1))
    T[unknown_idx, np.arange(unknown_idx.size)] = 1.0
    T[p, -1] = 1.0
    T[known_idx, -1] = -known_val
    return acc.transform(T)
