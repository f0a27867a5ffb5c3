"""Torque-model base parameters (alpha) for feedforward: from an estimate, beta, or pi.

alpha follows from the wrench-model base parameters beta when ``alpha = T beta``
(:func:`ident.baseparams.deduce`); otherwise :class:`~ident.errors.FeedforwardError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.baseparams import BaseParameters, base_parameters, deduce
from ident.errors import FeedforwardError, InputError
from ident.robot import Robot

Array = NDArray[np.float64]
DEDUCE_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class TorqueModel:
    """Torque-model base parameters alpha, with their covariance when known.

    Attributes
    ----------
    base : BaseParameters
        The torque model's base parameters (``base.model == "torque"``).
    values : ndarray, shape (a,)
    covariance : ndarray, shape (a, a) or None
    source : str
        Where alpha came from (e.g. ``"deduced from wrench base parameters"``).
    """

    base: BaseParameters
    values: Array
    covariance: Array | None = None
    source: str = ""
    transform: Array | None = field(default=None, repr=False)

    @property
    def names(self) -> tuple[str, ...]:
        return self.base.names


def torque_model_from_standard(
    robot: Robot, pi: ArrayLike, *, known: Mapping[str, float] | None = None
) -> TorqueModel:
    """alpha from standard parameters ``pi`` (p,), e.g. the true or CAD ones."""
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (robot.n_params,):
        raise InputError(f"pi must have shape ({robot.n_params},), got {pi.shape!r}")
    alpha_bp = base_parameters(robot, "torque", known=known)
    known_cols = alpha_bp.known_columns
    if known_cols.size and not np.allclose(
        pi[known_cols], alpha_bp.known_values, rtol=0, atol=1e-12
    ):
        raise FeedforwardError(
            "pi disagrees with the known parameters "
            f"{[robot.param_names[c] for c in known_cols]}: pass known= matching pi"
        )
    return TorqueModel(base=alpha_bp, values=alpha_bp.values(pi), source="standard parameters")


def torque_model_from_wrench(
    robot: Robot,
    beta_bp: BaseParameters,
    beta: ArrayLike,
    covariance: ArrayLike | None = None,
    *,
    tol: float = DEDUCE_TOL,
) -> TorqueModel:
    """alpha = T beta from wrench-model base parameters (and ``T Sigma T^T`` for the covariance).

    Raises
    ------
    FeedforwardError
        If alpha does not follow from beta (the relative residual of ``alpha = T beta`` is
        above ``tol``); the message names the torque parameters the wrench model misses.
    """
    beta = np.asarray(beta, dtype=float)
    if beta.shape != (beta_bp.n_base,):
        raise InputError(f"beta must have shape ({beta_bp.n_base},), got {beta.shape!r}")
    if not np.all(np.isfinite(beta)):
        raise FeedforwardError("the estimate has NaN or infinite base parameters")
    known_names = {beta_bp.standard_names[c]: v for c, v in beta_bp.known.items()}
    alpha_bp = base_parameters(robot, "torque", known=known_names)
    t_map, residual = deduce(alpha_bp, beta_bp)
    if residual > tol:
        fit = t_map @ beta_bp.matrix
        missing = [
            alpha_bp.names[j]
            for j in range(alpha_bp.n_base)
            if np.linalg.norm(alpha_bp.matrix[j] - fit[j])
            > tol * max(1.0, np.linalg.norm(alpha_bp.matrix[j]))
        ]
        raise FeedforwardError(
            f"the torque-model parameters of {robot.name!r} cannot be deduced from the "
            f"wrench-model ones measured on axes {list(beta_bp.axes)} (residual "
            f"{residual:.2e} > {tol:.0e}); the "
            f"base wrench does not determine {missing}. Identify with more sensor axes or with "
            "joint torques (combined model)."
        )
    cov = None
    if covariance is not None:
        cov_b = np.asarray(covariance, dtype=float)
        if cov_b.shape != (beta_bp.n_base, beta_bp.n_base):
            raise InputError(
                f"covariance must have shape ({beta_bp.n_base}, {beta_bp.n_base}), "
                f"got {cov_b.shape!r}"
            )
        cov = t_map @ cov_b @ t_map.T
    return TorqueModel(
        base=alpha_bp,
        values=t_map @ beta,
        covariance=cov,
        source=f"deduced from wrench base parameters (residual {residual:.1e})",
        transform=t_map,
    )


def _estimate_field(estimate: Any, *names: str) -> Any:
    for name in names:
        if isinstance(estimate, Mapping) and name in estimate:
            return estimate[name]
        if not isinstance(estimate, Mapping) and hasattr(estimate, name):
            return getattr(estimate, name)
    return None


def torque_model_from_estimate(
    estimate: Any, robot: Robot, *, tol: float = DEDUCE_TOL
) -> TorqueModel:
    """alpha from an estimate of the wrench-model base parameters.

    ``estimate`` is an :class:`ident.estimation.Estimate` or its JSON dict. Its base
    parameters are recomputed for ``robot`` with the estimate's axes and known parameters and
    matched by name; bias entries are dropped.

    Raises
    ------
    FeedforwardError
        If the estimate is not of the wrench model, belongs to another robot, or alpha cannot
        be deduced from it.
    InputError
        If ``robot`` has another fingerprint than the one the estimate records.
    """
    from ident.identification.provenance import check_robot

    check_robot(estimate, robot)  # the recorded fingerprint, when there is one
    model = _estimate_field(estimate, "model")
    if model not in (None, "wrench"):
        raise FeedforwardError(f"feedforward needs a wrench-model estimate, got model {model!r}")
    # an Estimate names its quantities beta1.. and gives each one's expression
    names = _estimate_field(estimate, "expressions") or _estimate_field(estimate, "names")
    names = list(names or [])
    values = _estimate_field(estimate, "values")
    values = np.asarray(values if values is not None else [], dtype=float)
    if not names or values.shape != (len(names),):
        raise FeedforwardError("the estimate has no base parameter names and values")
    cov = _estimate_field(estimate, "covariance")
    axes = _estimate_field(estimate, "axes") or robot.sensor.axes
    known = _estimate_field(estimate, "known")
    known = dict(known) if known is not None else None
    beta_bp = base_parameters(robot, "wrench", axes=tuple(axes), known=known)
    index = {name: i for i, name in enumerate(names)}
    missing = [n for n in beta_bp.names if n not in index]
    if missing:
        raise FeedforwardError(
            f"the estimate does not fit robot {robot.name!r}: it lacks the base parameters "
            f"{missing} (it has {names[:8]}{'...' if len(names) > 8 else ''})"
        )
    matrix = _estimate_field(estimate, "base_matrix")
    if matrix is not None:
        matrix = np.asarray(matrix, dtype=float)
        rows = np.array([index[n] for n in beta_bp.names], dtype=np.intp)
        if matrix.shape[1:] != beta_bp.matrix.shape[1:] or not np.allclose(
            matrix[rows], beta_bp.matrix, atol=1e-6
        ):
            raise FeedforwardError(
                f"the estimate's base parameters are not those of robot {robot.name!r} "
                "(their map from standard parameters differs): wrong robot or sensor axes"
            )
    pick = np.array([index[n] for n in beta_bp.names], dtype=np.intp)
    beta = values[pick]
    cov_beta = None
    if cov is not None:
        cov = np.asarray(cov, dtype=float)
        if cov.shape == (len(names), len(names)):
            cov_beta = cov[np.ix_(pick, pick)]
    return torque_model_from_wrench(robot, beta_bp, beta, cov_beta, tol=tol)
