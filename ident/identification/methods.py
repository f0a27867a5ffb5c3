"""The estimation methods by name: how each makes its estimator and reads its result.

:data:`METHODS` is the one table the CLI (``--method``), the HTTP API and the websocket
(``method``) are read through; a new estimator is one entry here (and its name in
:data:`~ident.identification.words.METHOD_NAMES`, which the front ends' choices read). Every entry
says how to make the estimator for a :class:`~ident.identification.problem.Problem` from the
user's options, how to read its result as a :class:`Fit`, and whether it is recursive
(recorded path, side accumulation for the diagnostics).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError, NotExcitedError
from ident.estimation.accumulate import Accumulation
from ident.estimation.base import Estimator
from ident.estimation.constrained import ConstrainedLeastSquares
from ident.estimation.lstsq import LeastSquares, solve_factor
from ident.estimation.online import GradientLaw, KalmanFilter, RecursiveLeastSquares
from ident.identification.problem import Problem

Array = NDArray[np.float64]
Options = Mapping[str, Any]


class Fit(NamedTuple):
    """What an estimator found, in the estimate's columns.

    Attributes
    ----------
    values, std : ndarray, shape (c,)
    covariance : ndarray, shape (c, c) or None
    diagnostics : dict
        Rank, condition numbers, residual RMS per row group, ...
    standard : ndarray, shape (10 n,) or None
        Physically consistent standard parameters (the physical fit only).
    """

    values: Array
    std: Array
    covariance: Array | None
    diagnostics: dict[str, Any]
    standard: Array | None = None


@dataclass(frozen=True)
class Method:
    """One estimation method.

    Attributes
    ----------
    name : str
    estimator : type
        Its estimator class (:mod:`ident.estimation`).
    make : callable
        ``make(problem, options, dt) -> estimator`` from the options the class takes
        (:meth:`build` picks them); sets the problem's known base parameters and names.
    collect : callable
        ``collect(estimator, accumulation, problem, noise_inflation) -> Fit`` after the rows.
    recursive : bool
        Sample-by-sample: a path of estimates is recorded and the rows are also accumulated
        for the batch diagnostics.
    fixed : frozenset of str
        Hyperparameters set by the layer, not by the user.
    start : callable, optional
        ``start(estimator, rows, options)`` before the first rows (the gradient law's default
        gain).
    passes : bool
        Several passes over the rows, each reweighting them by the last fit's residuals
        (:mod:`~ident.identification.robust`); batch, one process.
    """

    name: str
    estimator: type[Estimator]
    make: Callable[[Problem, Options, float | None], Estimator]
    collect: Callable[[Estimator, Accumulation, Problem, float], Fit]
    recursive: bool
    fixed: frozenset[str] = field(default=frozenset({"known"}))
    start: Callable[[Estimator, Array, Options], None] | None = None
    passes: bool = False

    @property
    def options(self) -> tuple[str, ...]:
        """The estimator options a user may set, sorted."""
        return tuple(sorted(set(self.estimator.param_names()) - self.fixed))

    def picked(self, options: Options) -> dict[str, Any]:
        """The options that this method's estimator takes (the others are ignored)."""
        takes = self.options
        return {k: v for k, v in options.items() if k in takes}

    def build(self, problem: Problem, options: Options, dt: float | None) -> Estimator:
        """The estimator for ``problem`` with the ``options`` it takes; ``dt`` in s."""
        return self.make(problem, self.picked(options), dt)


# -- make: from the options the estimator takes (Method.picked) --------------------------------
def _least_squares(weighting: str):
    def make(problem: Problem, options: Options, dt: float | None) -> Estimator:
        return LeastSquares(
            **options,
            weighting=weighting,
            known=problem.known_base,
            feature_names=problem.feature_names,
        )

    return make


def _constrained(problem: Problem, options: Options, dt: float | None) -> Estimator:
    opts = {"weighting": "wls" if problem.spec.model == "combined" else "ols", **options}
    physical = bool(opts.pop("physical", False))
    return ConstrainedLeastSquares(
        **opts,
        physical=physical,
        known=problem.known_base,
        base_matrix=problem.base.matrix if physical else None,
        standard_known=dict(problem.base.known) if physical else None,
        feature_names=problem.feature_names,
    )


def _gradient(problem: Problem, options: Options, dt: float | None) -> Estimator:
    return GradientLaw(**{"dt": dt or 1e-3, **options}, known=problem.known_base)


def _recursive(cls: type[Estimator]):
    def make(problem: Problem, options: Options, dt: float | None) -> Estimator:
        return cls(**options, known=problem.known_base)

    return make


def _default_gain(estimator: Estimator, a: Array, options: Options) -> None:
    """``Gamma^-1`` giving every column a rate of about 10 1/s on the first chunk."""
    if "gain" in options:
        return
    power = np.einsum("ngp,ngp->p", a, a) / max(a.shape[0], 1)
    estimator.set_params(gain=10.0 / np.where(power > 0, power, 1.0))


# -- collect -----------------------------------------------------------------------------------
def _collect_batch(estimator, acc: Accumulation, problem: Problem, inflation: float) -> Fit:
    return Fit(
        values=estimator.coef_,
        std=estimator.std_,
        covariance=estimator.covariance_,
        diagnostics=estimator.diagnostics_,
    )


def _collect_constrained(estimator, acc: Accumulation, problem: Problem, inflation: float) -> Fit:
    diagnostics = estimator.diagnostics_
    return Fit(
        values=estimator.coef_,
        std=estimator.std_,
        covariance=estimator.covariance_,
        diagnostics=diagnostics,
        standard=estimator.standard_,
    )


def _collect_recursive(estimator, acc: Accumulation, problem: Problem, inflation: float) -> Fit:
    """The final estimate, with the data's diagnostics from the side accumulation."""
    coef = estimator.coef_
    diag: dict[str, Any] = {"n_samples": int(estimator.n_samples_seen_)}
    group_rss = acc.group_rss(coef)
    diag["residual_rms"] = [float(v) for v in np.sqrt(group_rss / np.maximum(acc.n_rows, 1))]
    try:
        sol = solve_factor(*acc.factor(), acc.n_total, names=problem.names,
                           variance_inflation=inflation)  # fmt: skip
        diag.update(
            rank=sol.rank,
            condition_number=sol.condition_number,
            scaled_condition_number=sol.scaled_condition_number,
            weak_directions=list(sol.weak),
            batch_values=[float(v) for v in sol.coef],
        )
    except NotExcitedError as exc:
        diag.update(rank=exc.rank, unidentifiable=list(exc.unidentifiable))
    cov = estimator.covariance_
    if cov is not None and estimator.noise_var == 1.0:
        # P is the covariance for unit noise variance: scale by the residual variance
        dof = max(acc.n_total - problem.n_columns, 1)
        cov = cov * float(group_rss.sum()) / dof * inflation
    std = np.full(coef.size, np.nan) if cov is None else np.sqrt(np.clip(np.diag(cov), 0, None))
    # known values have no uncertainty, whatever the scaling (the gradient law has no P)
    known = np.array(sorted(problem.known_base), dtype=np.intp)
    std[known] = 0.0
    if cov is not None:
        cov = np.array(cov, dtype=float)
        cov[known, :] = 0.0
        cov[:, known] = 0.0
    diag["innovation_rms"] = [float(v) for v in estimator.residual_rms_]
    return Fit(values=coef, std=std, covariance=cov, diagnostics=diag)


_LEAST_SQUARES_FIXED = frozenset({"known", "weighting", "feature_names"})
_CONSTRAINED_FIXED = frozenset({"known", "feature_names", "base_matrix", "standard_known"})
_TABLE = (
    Method("ols", LeastSquares, _least_squares("ols"), _collect_batch, recursive=False,
           fixed=_LEAST_SQUARES_FIXED),
    Method("wls", LeastSquares, _least_squares("wls"), _collect_batch, recursive=False,
           fixed=_LEAST_SQUARES_FIXED),
    Method("constrained", ConstrainedLeastSquares, _constrained, _collect_constrained,
           recursive=False, fixed=_CONSTRAINED_FIXED),
    Method("irls", LeastSquares, _least_squares("wls"), _collect_batch, recursive=False,
           fixed=_LEAST_SQUARES_FIXED, passes=True),
    Method("gradient", GradientLaw, _gradient, _collect_recursive, recursive=True,
           start=_default_gain),
    Method("rls", RecursiveLeastSquares, _recursive(RecursiveLeastSquares), _collect_recursive,
           recursive=True),
    Method("kalman", KalmanFilter, _recursive(KalmanFilter), _collect_recursive,
           recursive=True),
)  # fmt: skip
METHODS: Mapping[str, Method] = MappingProxyType({m.name: m for m in _TABLE})
"""Every estimation method by name: ``ols``, ``wls``, ``constrained``, ``irls`` (Huber,
iteratively reweighted), ``gradient``, ``rls``, ``kalman``."""


def method_named(name: str) -> Method:
    """The method called ``name``; :class:`InputError` listing the methods otherwise."""
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise InputError(f"method must be one of {tuple(METHODS)}, got {name!r}") from None
