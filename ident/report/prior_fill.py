"""The directions of the standard parameters the data leave free, filled from a prior.

The data fix only the base parameters ``beta = A pi``; in the null space of ``A`` (over the
parameters not known) the solver's values are arbitrary. :func:`fill_from_prior` takes them
from a prior (the URDF's parameters): the weighted projection of ``prior - pi_solver`` onto
that null space, so ``A pi`` is unchanged to rounding; when that point is not physically
consistent, the consistent point of the null space nearest it (a small semidefinite program),
then if needed the largest consistent fraction of the step. Used by
:func:`ident.report.urdf.export_urdf`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError, ParameterError
from ident.estimation.estimate import Estimate
from ident.params import PARAMS_PER_LINK, min_pseudo_inertia_eigenvalues, param_index

Array = NDArray[np.float64]

_CONSISTENCY_TOL = 1e-9  # relative, of the smallest pseudo-inertia eigenvalue


@dataclass(frozen=True)
class PriorFill:
    """How the directions the data leave free were filled from the URDF.

    Attributes
    ----------
    directions : int
        Dimension of the null space of the base map over the parameters not known: the
        standard-parameter directions the estimate does not determine.
    fraction : float
        1.0: the whole step was taken; less: the largest part of it that is physically
        consistent; 0.0: the solver's values (no consistent step).
    base_change : float
        ``max |A (pi - pi_solver)|``: what the filling changed in the base parameters
        (rounding only).
    nearest : bool
        Whether the URDF's projection was not physically consistent and the nearest
        consistent point in the null space was taken instead.
    """

    directions: int
    fraction: float
    base_change: float
    nearest: bool = False

    def summary_line(self) -> str:
        if self.directions == 0:
            return "unidentifiable directions: none (the data determine every parameter)"
        line = (
            f"unidentifiable directions: {self.directions}, filled from the URDF prior (the "
            f"base parameters kept: max change {self.base_change:.1e})"
        )
        if self.nearest:
            line += (
                "; the URDF's values there are not physically consistent with the identified "
                "ones: the nearest consistent parameters written"
            )
        if self.fraction < 1.0:
            line += f"; {100 * self.fraction:.3g} % of the way (physical consistency)"
        return line


def is_consistent(pi: Array) -> bool:
    """Whether every link's pseudo-inertia of ``pi`` (shape (10 n,)) is positive semidefinite,
    to a relative tolerance of its largest parameter."""
    links = pi.reshape(-1, PARAMS_PER_LINK)
    scale = np.maximum(np.abs(links).max(axis=1), 1e-300)
    return bool(np.all(min_pseudo_inertia_eigenvalues(pi) >= -_CONSISTENCY_TOL * scale))


def _free_columns(estimate: Estimate, p: int) -> NDArray[np.intp]:
    """The standard parameters that are not known (the known ones are written as given)."""
    n = p // PARAMS_PER_LINK
    known = set()
    for name in estimate.known:
        try:
            known.add(param_index(name, n))
        except ParameterError:  # a known base parameter (betaN)
            continue
    return np.array([c for c in range(p) if c not in known], dtype=np.intp)


def _scales(prior: Array) -> Array:
    """Per parameter, the size of a unit of each kind: the link's mass (at least 1 kg) times
    1 for the mass, 0.1 m for the first moments, 0.01 m² for the inertias (as the physical
    fit's prior)."""
    masses = np.repeat(np.maximum(np.abs(prior[::PARAMS_PER_LINK]), 1.0), PARAMS_PER_LINK)
    unit = np.tile([1.0, 0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01], prior.size // 10)
    return masses * unit


def _nearest_consistent(standard: Array, null: Array, weight: Array, target: Array) -> Array:
    """The step ``null @ z`` nearest ``target`` (weighted) with every link's pseudo-inertia
    positive semidefinite (cvxpy, Clarabel); zero when the solver fails."""
    import cvxpy as cp

    from ident.params import pseudo_inertia

    to_j = np.stack([pseudo_inertia(e).ravel() for e in np.eye(PARAMS_PER_LINK)], axis=1)
    z = cp.Variable(null.shape[1])
    x = standard + null @ z
    cons = []
    for i in range(standard.size // PARAMS_PER_LINK):
        block = slice(PARAMS_PER_LINK * i, PARAMS_PER_LINK * (i + 1))
        j = cp.Variable((4, 4), PSD=True)
        cons.append(cp.vec(j, order="C") == to_j @ x[block])
    problem = cp.Problem(cp.Minimize(cp.sum_squares(cp.multiply(weight, null @ z - target))), cons)
    try:
        problem.solve(solver="CLARABEL")
    except cp.error.SolverError:
        return np.zeros_like(standard)
    if problem.status not in ("optimal", "optimal_inaccurate") or z.value is None:
        return np.zeros_like(standard)
    return null @ np.asarray(z.value, dtype=float)


def fill_from_prior(estimate: Estimate, standard: Array, prior: Array) -> tuple[Array, PriorFill]:
    """``standard`` with its unidentifiable directions taken from ``prior`` (module notes).

    The step is the weighted projection of ``prior - standard`` onto the null space of the
    base map (weights :func:`_scales`: kilograms, decimetres and square decimetres of the
    link's mass weigh alike); when it is not physically consistent, the step in the null space
    nearest it that is (a small semidefinite program); then, if still needed, the largest
    consistent fraction of the step (bisection: the consistent set is convex and holds the
    solver's values).

    Parameters
    ----------
    estimate : Estimate
        Its ``base_matrix`` A (``beta = A pi``) and known parameters.
    standard : ndarray, shape (p,)
        The solver's standard parameters (physically consistent), known ones at their values.
    prior : ndarray, shape (p,)
        The URDF's.

    Returns
    -------
    standard : ndarray, shape (p,)
        With ``A standard`` unchanged (to rounding), physically consistent.
    fill : PriorFill
    """
    from scipy.linalg import null_space

    if estimate.base_matrix is None or estimate.base_matrix.shape[1] != standard.size:
        raise InputError(
            "the estimate has no base map of the standard parameters to fill the "
            "unidentifiable directions with; export with --prior none"
        )
    matrix = np.asarray(estimate.base_matrix, dtype=float)
    free = _free_columns(estimate, standard.size)
    basis = null_space(matrix[:, free]) if free.size else np.zeros((0, 0))
    if basis.shape[1] == 0:
        return standard, PriorFill(0, 1.0, 0.0)
    null = np.zeros((standard.size, basis.shape[1]))
    null[free] = basis
    weight, target = 1.0 / _scales(prior), prior - standard
    z, *_ = np.linalg.lstsq(weight[:, None] * null, weight * target, rcond=None)
    step, nearest = null @ z, False
    if not is_consistent(standard + step):
        step, nearest = _nearest_consistent(standard, null, weight, target), True
    fraction = 1.0
    if not is_consistent(standard + step):
        low, high = 0.0, 1.0  # consistent at 0 (the solver's), not at 1; a convex set
        for _ in range(40):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if is_consistent(standard + mid * step) else (low, mid)
        fraction = low
    filled = standard + fraction * step
    for name, value in estimate.known.items():  # exactly as given (a no-op: not in the step)
        try:
            filled[param_index(name, standard.size // PARAMS_PER_LINK)] = value
        except ParameterError:
            continue
    change = float(np.abs(matrix @ (filled - standard)).max())
    return filled, PriorFill(int(basis.shape[1]), fraction, change, nearest)
