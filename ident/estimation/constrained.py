"""Constrained least squares with cvxpy on the R factor: bounds, known values, physics.

The data enter only through the accumulated square factor (``||A x - y||^2 = ||R x - z||^2 +
rss``, :mod:`ident.estimation.accumulate`), so the convex problem has p variables and a p x p
data matrix whatever the number of samples. Solved with Clarabel by default, SCS as fallback.

Problem, over the regressor columns ``x`` (base parameters, then any extra columns such as
sensor biases)::

    minimize    ||R_s u - z||^2 / c  +  lambda / n_pi * ||(pi - pi_prior) / s_prior||^2
    subject to  x = u / scale,  lower <= x <= upper,  x_k = known_k,
                (physical)  x[:b] = K pi,  J_i(pi_i) >> eps*1 for every link i,
                            pi_j = standard_known_j

where ``R_s`` is R with unit-norm columns, ``c = ||z||^2 + rss`` (the data's total energy, so
the data term is dimensionless), ``K`` the base-parameter map (b, 10 n) and ``J_i`` the 4x4
pseudo-inertia of link i (Wensing et al. 2017), positive semidefinite exactly when the link's
parameters come from a non-negative mass density. The variables of the physical problem are the
pseudo-inertias themselves (PSD by construction); the standard parameters are their linear
image. ``lambda`` (``prior_weight``) is small by default: the prior only chooses among
parameters that explain the data equally well (the directions the data do not see).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.errors import InputError, NotExcitedError, SolverError
from ident.estimation.accumulate import accumulate, empty
from ident.estimation.base import BatchEstimator
from ident.estimation.lstsq import LeastSquares
from ident.params import PARAMS_PER_LINK, min_pseudo_inertia_eigenvalues

if TYPE_CHECKING:
    import cvxpy as cp

# cvxpy (with scipy.stats, ~1 s to import) is loaded by the fits, not by this module: the
# estimator tables and the CLI's --help name this class without paying for it.
SOLVERS: tuple[str, ...] = ("CLARABEL", "SCS")
#: ``cvxpy.OPTIMAL`` and ``cvxpy.OPTIMAL_INACCURATE`` (tests check the spelling)
ACCEPTED = ("optimal", "optimal_inaccurate")
#: tight defaults so that unconstrained problems match the closed form to ~1e-10
CLARABEL_OPTIONS: dict[str, Any] = {
    "tol_gap_abs": 1e-11,
    "tol_gap_rel": 1e-11,
    "tol_feas": 1e-11,
    "tol_ktratio": 1e-10,
    "max_iter": 400,
}
SCS_OPTIONS: dict[str, Any] = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000}


def _pseudo_inertia_basis() -> NDArray[np.float64]:
    """``B`` (10, 4, 4) with the link's parameters ``pi_j = <B_j, J>`` (linear in J)."""
    # pi = from_pseudo_inertia(J): m = J33, h = J[:3,3], I = tr(S) 1 - S with S = J[:3,:3].
    basis = np.zeros((PARAMS_PER_LINK, 4, 4))
    basis[0, 3, 3] = 1.0
    for k in range(3):  # first moments: symmetric entries, half each
        basis[1 + k, k, 3] = basis[1 + k, 3, k] = 0.5
    pairs = {4: (0, 0), 5: (0, 1), 6: (1, 1), 7: (0, 2), 8: (1, 2), 9: (2, 2)}
    for j, (a, b) in pairs.items():
        if a == b:
            basis[j, :3, :3] = np.eye(3)
            basis[j, a, a] -= 1.0
        else:
            basis[j, a, b] = basis[j, b, a] = -0.5
    return basis


_BASIS = _pseudo_inertia_basis()
#: ``pi_link = _BASIS_MAT @ vec(J)`` (each B_j is symmetric, so vec order does not matter)
_BASIS_MAT = _BASIS.reshape(PARAMS_PER_LINK, 16)


def link_parameters_expr(J: cp.Variable) -> cp.Expression:
    """The 10 standard parameters of one link as an affine cvxpy expression of its J."""
    import cvxpy as cp

    return _BASIS_MAT @ cp.vec(J, order="F")


def _as_bounds(bounds: Mapping[int, float] | ArrayLike | None, p: int, what: str):
    if bounds is None:
        return {}
    if isinstance(bounds, Mapping):
        out = {int(k): float(v) for k, v in bounds.items()}
    else:
        arr = np.asarray(bounds, dtype=float)
        if arr.shape != (p,):
            raise InputError(f"{what} must have shape ({p},) or be a mapping, got {arr.shape!r}")
        out = {i: float(v) for i, v in enumerate(arr) if np.isfinite(v)}
    for k in out:
        if not 0 <= k < p:
            raise InputError(f"{what}: column {k} is out of range for {p} columns")
    return out


class ConstrainedLeastSquares(BatchEstimator):
    """Least squares under bounds, known values and physical consistency (cvxpy).

    Parameters
    ----------
    known : mapping of int to float, optional
        Columns with known values, imposed as equality constraints; ``coef_`` holds the values
        as given (assigned after the solve, bit for bit), their std and covariance are 0.
    lower, upper : array_like of shape (p,) or mapping of int to float, optional
        Bounds on the columns (``-inf``/``inf`` or missing keys: unbounded).
    physical : bool
        Impose physical consistency of the standard parameters (needs ``base_matrix``).
    base_matrix : array_like, shape (b, 10 n), optional
        ``K`` with ``x[:b] = K pi`` (from :attr:`ident.baseparams.BaseParameters.matrix`).
    standard_known : mapping of int to float, optional
        Known standard parameters (columns of ``pi``), imposed when ``physical`` and held as
        given in ``standard_``.
    prior : array_like, shape (10 n,), optional
        Prior standard parameters (URDF/CAD) to regularize towards (default: zeros).
    prior_std : array_like, shape (10 n,) or float, optional
        Scale of each parameter's deviation from the prior (default: per link, the mass for
        m, mass times 0.1 m for first moments, mass times 0.01 m^2 for inertias, floored).
    prior_weight : float
        ``lambda``; 0 disables the regularizer.
    min_eigenvalue : float
        ``eps``: the pseudo-inertias must satisfy ``J >> eps * 1`` (kg·m²).
    weighting : {"ols", "wls"}
        Equal group weights, or the two-step weights of :class:`LeastSquares`.
    noise_std : array_like, shape (g,), optional
        Known noise level per group (WLS in one step).
    accumulation : {"qr", "normal"}
    solver : {"CLARABEL", "SCS"}
        First solver to try; the other is the fallback.
    solver_options : mapping, optional
        Extra options for the first solver.
    feature_names : sequence of str, optional

    Attributes
    ----------
    coef_ : ndarray, shape (p,)
    standard_ : ndarray, shape (10 n,) or None
        Physically consistent standard parameters (``physical=True``).
    covariance_ : ndarray, shape (p, p)
        The unconstrained (OLS/WLS) covariance on the free columns, an approximation near
        active constraints (NaN when the data alone are rank deficient); zero rows and columns
        for the known columns.
    std_ : ndarray, shape (p,)
    status_ : str
        cvxpy status of the accepted solve (``"optimal"`` or ``"optimal_inaccurate"``).
    solver_ : str
        The solver that produced the result.
    min_eigenvalues_ : ndarray, shape (n,) or None
        Smallest pseudo-inertia eigenvalue of every link (``physical=True``).
    residual_rms_ : ndarray, shape (g,)
        Of ``coef_`` as returned (known values as given).
    n_samples_seen_ : int
    diagnostics_ : dict
    """

    learned_attributes = (
        "coef_",
        "standard_",
        "covariance_",
        "std_",
        "status_",
        "solver_",
        "min_eigenvalues_",
        "residual_rms_",
        "n_samples_seen_",
        "diagnostics_",
        "accumulation_",
    )
    _partitions_rows = False

    def __init__(
        self,
        *,
        known: Mapping[int, float] | None = None,
        lower: Mapping[int, float] | ArrayLike | None = None,
        upper: Mapping[int, float] | ArrayLike | None = None,
        physical: bool = False,
        base_matrix: ArrayLike | None = None,
        standard_known: Mapping[int, float] | None = None,
        prior: ArrayLike | None = None,
        prior_std: ArrayLike | float | None = None,
        prior_weight: float = 1e-6,
        min_eigenvalue: float = 0.0,
        weighting: str = "ols",
        noise_std: ArrayLike | None = None,
        accumulation: str = "qr",
        solver: str = "CLARABEL",
        solver_options: Mapping[str, Any] | None = None,
        feature_names: Sequence[str] | None = None,
    ) -> None:
        self.known = known
        self.lower = lower
        self.upper = upper
        self.physical = physical
        self.base_matrix = base_matrix
        self.standard_known = standard_known
        self.prior = prior
        self.prior_std = prior_std
        self.prior_weight = prior_weight
        self.min_eigenvalue = min_eigenvalue
        self.weighting = weighting
        self.noise_std = noise_std
        self.accumulation = accumulation
        self.solver = solver
        self.solver_options = solver_options
        self.feature_names = feature_names

    def _init_state(self, n_groups: int, n_params: int, n_unknown: int) -> None:
        if self.solver not in SOLVERS:
            raise InputError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        self._acc = empty(n_params, n_groups, kind=self.accumulation)

    def _partial_fit(self, A: NDArray[np.float64], y: NDArray[np.float64]) -> None:
        self._acc = accumulate(self._acc, A, y)
        self._cache = None

    def _finish(self) -> None:
        self._solve()

    # -- the problem -----------------------------------------------------------------------------
    def _weights(self) -> tuple[NDArray[np.float64], Any]:
        """Group weights (two-step WLS) and the unconstrained solution (or None)."""
        acc = self._acc
        ls = LeastSquares(
            weighting=self.weighting,
            noise_std=self.noise_std,
            known=self.known,
            feature_names=self.feature_names,
        )
        try:
            ls.fit_accumulation(acc, self._state["n_samples"])
        except NotExcitedError:
            if not (self.physical or self.lower is not None or self.upper is not None):
                raise
            return np.ones(acc.n_groups), None
        return ls.weights_, ls

    def _solve(self) -> dict[str, Any]:
        self._check_fitted()
        if self._cache is not None:
            return self._cache
        acc = self._acc
        p = acc.n_params
        known_idx, known_val, _ = self._state["known"]
        weights, ls = self._weights()
        R, z, rss = acc.factor(weights)
        norms = np.linalg.norm(R, axis=0)
        scale = np.where(norms > 0, norms, 1.0)
        energy = float(z @ z + rss) or 1.0

        import cvxpy as cp

        u = cp.Variable(p)
        x = cp.multiply(1.0 / scale, u)
        cons = []
        if known_idx.size:
            cons.append(u[known_idx] == known_val * scale[known_idx])
        lower = _as_bounds(self.lower, p, "lower")
        upper = _as_bounds(self.upper, p, "upper")
        if lower:
            idx = np.array(sorted(lower))
            cons.append(u[idx] >= np.array([lower[i] for i in idx]) * scale[idx])
        if upper:
            idx = np.array(sorted(upper))
            cons.append(u[idx] <= np.array([upper[i] for i in idx]) * scale[idx])
        objective = cp.sum_squares(R @ np.diag(1.0 / scale) @ u - z) / energy
        pi_expr = None
        links: list[cp.Variable] = []
        if self.physical:
            K = self._base_matrix(p)
            b, n_std = K.shape
            n_links = n_std // PARAMS_PER_LINK
            links = [cp.Variable((4, 4), PSD=True) for _ in range(n_links)]
            pi_expr = cp.hstack([link_parameters_expr(J) for J in links])
            cons.append(x[:b] == K @ pi_expr)
            if self.min_eigenvalue > 0:
                cons += [J - self.min_eigenvalue * np.eye(4) >> 0 for J in links]
            for k, v in (self.standard_known or {}).items():
                if not 0 <= int(k) < n_std:
                    raise InputError(f"standard_known column {k} out of range for {n_std}")
                cons.append(pi_expr[int(k)] == float(v))
            if self.prior_weight > 0:
                prior, prior_std = self._prior(n_std)
                objective = objective + self.prior_weight / n_std * cp.sum_squares(
                    cp.multiply(1.0 / prior_std, pi_expr - prior)
                )
        elif ls is None:
            raise NotExcitedError(
                "the data do not excite the parameters and nothing else determines them"
            )
        problem = cp.Problem(cp.Minimize(objective), cons)
        status, solver_used, attempts = self._run(problem)
        # The solver meets the equality constraints to its tolerance (and in the scaled
        # variables u = x * scale): the known values are assigned as given, not read back.
        coef = np.array(x.value, dtype=float)
        coef[known_idx] = known_val
        standard = None
        if pi_expr is not None:
            standard = np.array(pi_expr.value, dtype=float)
            for k, v in (self.standard_known or {}).items():
                standard[int(k)] = float(v)
        min_eigs = None if standard is None else min_pseudo_inertia_eigenvalues(standard)
        group_rss = acc.group_rss(coef)  # of the vector returned, known values as given
        if ls is not None:
            cov = np.array(ls.covariance_, dtype=float)
            std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        else:
            cov, std = np.full((p, p), np.nan), np.full(p, np.nan)
        cov[known_idx, :] = 0.0  # a known value has no uncertainty
        cov[:, known_idx] = 0.0
        std[known_idx] = 0.0
        self._cache = {
            "coef_": coef,
            "standard_": standard,
            "covariance_": cov,
            "std_": std,
            "status_": status,
            "solver_": solver_used,
            "min_eigenvalues_": min_eigs,
            "residual_rms_": np.sqrt(group_rss / np.maximum(acc.n_rows, 1)),
            "attempts": attempts,
            "objective": float(problem.value),
            "weights": weights,
            "ls": ls,
        }
        return self._cache

    def _base_matrix(self, p: int) -> NDArray[np.float64]:
        if self.base_matrix is None:
            raise InputError("physical=True needs base_matrix (b, 10 n): the map x[:b] = K pi")
        K = np.asarray(self.base_matrix, dtype=float)
        if K.ndim != 2 or K.shape[0] > p or K.shape[1] % PARAMS_PER_LINK or K.shape[1] == 0:
            raise InputError(f"base_matrix must have shape (b <= {p}, 10 n), got {K.shape!r}")
        return K

    def _prior(self, n_std: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        prior = np.zeros(n_std) if self.prior is None else np.asarray(self.prior, dtype=float)
        if prior.shape != (n_std,) or not np.all(np.isfinite(prior)):
            raise InputError(f"prior must be {n_std} finite numbers, got shape {prior.shape!r}")
        if self.prior_std is not None:
            s = np.broadcast_to(np.asarray(self.prior_std, dtype=float), (n_std,)).copy()
        else:
            masses = np.repeat(np.maximum(np.abs(prior[::PARAMS_PER_LINK]), 1.0), PARAMS_PER_LINK)
            unit = np.tile([1.0, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01], n_std // 10)
            s = masses * unit
        if np.any(~np.isfinite(s)) or np.any(s <= 0):
            raise InputError("prior_std must be positive and finite")
        return prior, s

    def _run(self, problem: cp.Problem) -> tuple[str, str, list[dict[str, str]]]:
        import cvxpy as cp

        order = [self.solver] + [s for s in SOLVERS if s != self.solver]
        attempts = []
        for i, name in enumerate(order):
            opts = dict(CLARABEL_OPTIONS if name == "CLARABEL" else SCS_OPTIONS)
            if i == 0 and self.solver_options:
                opts.update(self.solver_options)
            try:
                problem.solve(solver=name, **opts)
            except cp.error.SolverError as exc:
                attempts.append({"solver": name, "status": f"error: {exc}"})
                continue
            attempts.append({"solver": name, "status": str(problem.status)})
            if problem.status in ACCEPTED:
                return str(problem.status), name, attempts
        raise SolverError(
            "the constrained least-squares problem was not solved: "
            + "; ".join(f"{a['solver']}: {a['status']}" for a in attempts)
        )

    # -- learned attributes ----------------------------------------------------------------------
    coef_ = property(lambda self: self._solve()["coef_"], doc="Estimates, shape (p,).")
    standard_ = property(lambda self: self._solve()["standard_"], doc="Standard params or None.")
    covariance_ = property(lambda self: self._solve()["covariance_"], doc="Approx. covariance.")
    std_ = property(lambda self: self._solve()["std_"], doc="Approx. standard deviations.")
    status_ = property(lambda self: self._solve()["status_"], doc="Solver status.")
    solver_ = property(lambda self: self._solve()["solver_"], doc="Solver used.")
    min_eigenvalues_ = property(
        lambda self: self._solve()["min_eigenvalues_"], doc="Min pseudo-inertia eigenvalues."
    )
    residual_rms_ = property(lambda self: self._solve()["residual_rms_"], doc="RMS per group.")

    @property
    def accumulation_(self):
        self._check_fitted()
        return self._acc

    @property
    def diagnostics_(self) -> dict[str, Any]:
        c = self._solve()
        out: dict[str, Any] = {
            "status": c["status_"],
            "solver": c["solver_"],
            "attempts": c["attempts"],
            "objective": c["objective"],
            "residual_rms": [float(v) for v in c["residual_rms_"]],
            "weights": [float(v) for v in c["weights"]],
            "n_rows": int(self._acc.n_total),
            "n_samples": int(self._state["n_samples"]),
        }
        if c["min_eigenvalues_"] is not None:
            out["min_pseudo_inertia_eigenvalues"] = [float(v) for v in c["min_eigenvalues_"]]
        if c["ls"] is not None:
            out["unconstrained"] = c["ls"].diagnostics_
        return out
