"""Base parameters: the identifiable combinations of the standard inertial parameters.

The regressor is stacked at a few hundred random states; its columns are visited in a fixed
preference order (rotational inertias first, then first moments, then masses; links from the
base outwards) and a column is kept when it is independent of those kept before it
(Gautier 1990, by QR). Each dependent column is a linear combination of the kept ones, so
with ``X_dep = X_kept K``::

    X pi = X_kept (pi_kept + K pi_dep) = X_kept beta

and every base parameter is named by its expression, e.g. ``Izz2 + 1*m3``. The map is computed
for the base-wrench model on the measured axes (beta), the joint-torque model (alpha), or both
stacked, after known standard parameters are moved out (their columns go to the right-hand
side).

Examples
--------
>>> from ident.robot import planar3
>>> bp = base_parameters(planar3())
>>> bp.names[0]
'Izz3'
>>> [round(v, 3) for v in bp.values(planar3().nominal)]
[0.333, 0.5, 1.333, 1.5, 2.333, 2.5]
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.blas import one_blas_thread
from ident.errors import InputError
from ident.regressors import base_wrench, gravity_wrench, joint_torque
from ident.robot import WRENCH_AXES, Robot

Array = NDArray[np.float64]
Model = Literal["wrench", "torque", "combined", "gravity"]
MODELS: tuple[str, ...] = ("wrench", "torque", "combined")
"""The dynamic models: rows of a moving robot (what an excitation trajectory is designed for)."""
GRAVITY = "gravity"
ALL_MODELS: tuple[str, ...] = (*MODELS, GRAVITY)
"""Every model: the dynamic ones and ``gravity``, the base wrench of static postures."""

DEPENDENCE_TOLERANCE = 1e-4
"""Default relative tolerance of the grouping (see :func:`base_parameters`)."""

# Preference order of the parameter kinds: the first kept wins a name (the paper's grouping).
_KIND_PREFERENCE = ("Izz", "Iyy", "Ixx", "Iyz", "Ixz", "Ixy", "mx", "my", "mz", "m")


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """A minimal parameterization ``beta = matrix @ pi`` of one regressor model.

    Attributes
    ----------
    robot_name : str
    model : {"wrench", "torque", "combined"}
    axes : tuple of str
        Measured wrench axes used (empty for the torque model).
    columns : ndarray of int, shape (b,)
        The standard parameter kept for each base parameter (the regressor's base columns).
    matrix : ndarray, shape (b, p)
        ``beta = matrix @ pi``; zero in the columns of known parameters.
    names : tuple of str
        Each base parameter as an expression of standard parameters.
    known : mapping of int to float
        Known standard parameters (column -> value), moved to the right-hand side.
    unidentifiable : tuple of str
        Standard parameters with no effect on the model at all.
    standard_names : tuple of str
    """

    robot_name: str
    model: str
    axes: tuple[str, ...]
    columns: NDArray[np.intp]
    matrix: Array
    names: tuple[str, ...]
    known: Mapping[int, float]
    unidentifiable: tuple[str, ...]
    standard_names: tuple[str, ...]

    @property
    def n_base(self) -> int:
        """Number of base parameters b."""
        return len(self.columns)

    @cached_property
    def known_columns(self) -> NDArray[np.intp]:
        return np.array(sorted(self.known), dtype=np.intp)

    @cached_property
    def known_values(self) -> Array:
        return np.array([self.known[c] for c in self.known_columns], dtype=float)

    def values(self, pi: ArrayLike) -> Array:
        """Base parameters ``beta`` (b,) of standard parameters ``pi`` (p,)."""
        p = np.asarray(pi, dtype=float)
        if p.shape != (self.matrix.shape[1],):
            raise InputError(f"pi must have shape ({self.matrix.shape[1]},), got {p.shape!r}")
        return self.matrix @ p

    def regressor(self, x: ArrayLike) -> Array:
        """Base-parameter regressor: the kept columns of a standard regressor ``(..., p)``."""
        x = np.asarray(x)
        if x.shape[-1] != self.matrix.shape[1]:
            raise InputError(
                f"regressor must have {self.matrix.shape[1]} standard columns, got {x.shape[-1]}"
            )
        return x[..., self.columns]

    def known_contribution(self, x: ArrayLike) -> Array:
        """What the known parameters add to the model, ``x[..., known] @ values``, ``(...,)``."""
        x = np.asarray(x)
        if not self.known:
            return np.zeros(x.shape[:-1])
        return x[..., self.known_columns] @ self.known_values

    def expression(self, j: int) -> str:
        """Name of base parameter ``j`` (same as ``names[j]``)."""
        return self.names[j]

    def table(self, pi: ArrayLike | None = None) -> list[dict]:
        """Rows ``{"index", "name", "column", "value"}`` for printing or JSON."""
        values = self.values(pi) if pi is not None else [None] * self.n_base
        return [
            {
                "index": j + 1,
                "name": self.names[j],
                "column": self.standard_names[c],
                "value": None if values[j] is None else float(values[j]),
            }
            for j, c in enumerate(self.columns)
        ]


def _random_states(robot: Robot, n_samples: int, seed: int) -> tuple[Array, Array, Array]:
    rng = np.random.default_rng(seed)
    n = robot.n_joints
    limits = robot.position_limits
    lower = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -np.pi)
    upper = np.where(np.isfinite(limits[:, 1]), limits[:, 1], np.pi)
    q = rng.uniform(lower, upper, size=(n_samples, n))
    dq = rng.normal(size=(n_samples, n))
    ddq = rng.normal(size=(n_samples, n))
    return q, dq, ddq


def stacked_regressor(
    robot: Robot,
    model: str,
    q: Array,
    dq: Array,
    ddq: Array,
    axes: Sequence[str] | None = None,
) -> Array:
    """The standard regressor of ``model`` at the given states, rows stacked, ``(N * rows, p)``.

    Wrench rows are on ``axes`` of the sensor frame (default: the sensor's measured axes). The
    ``gravity`` model's rows are the static base wrench ``G(q)`` on those axes (``dq`` and
    ``ddq`` unused).
    """
    blocks = []
    if model == GRAVITY:
        axes = robot.sensor.axes if axes is None else tuple(axes)
        sensor = robot.sensor.replace(axes=axes)
        blocks.append(np.einsum("ka,nap->nkp", sensor.matrix, gravity_wrench(robot, q)))
    if model in ("wrench", "combined"):
        axes = robot.sensor.axes if axes is None else tuple(axes)
        sensor = robot.sensor.replace(axes=axes)
        w = base_wrench(robot, q, dq, ddq)
        blocks.append(np.einsum("ka,nap->nkp", sensor.matrix, w))
    if model in ("torque", "combined"):
        blocks.append(joint_torque(robot, q, dq, ddq))
    if not blocks:
        raise InputError(f"model must be one of {ALL_MODELS}, got {model!r}")
    return np.concatenate(blocks, axis=1).reshape(-1, robot.n_params)


def gravity_vectors(robot: Robot, gravities: Sequence[ArrayLike] | None) -> tuple[Array, ...]:
    """The distinct gravity vectors (3,) of ``gravities`` (m/s², root frame), in order.

    None or empty: the robot's own gravity alone.

    Raises
    ------
    InputError
        On a vector that is not three finite numbers.
    """
    out: list[Array] = []
    for g in gravities or (robot.gravity,):
        v = np.asarray(g, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise InputError(f"a gravity vector must be 3 finite numbers, got {g!r}")
        if not any(np.array_equal(v, w) for w in out):
            out.append(v)
    return tuple(out)


def regressor_under(
    robot: Robot,
    model: str,
    states: tuple[Array, Array, Array],
    axes: Sequence[str] | None,
    gravities: Sequence[Array],
) -> Array:
    """:func:`stacked_regressor` at ``states`` under every gravity vector, rows stacked."""
    q, dq, ddq = states
    blocks = []
    for g in gravities:
        under = robot if np.array_equal(g, robot.gravity) else robot.replace(gravity=g)
        blocks.append(stacked_regressor(under, model, q, dq, ddq, axes))
    return np.concatenate(blocks, axis=0)


# Significant digits of the coefficients in the expressions: enough to tell the groupings
# apart, few enough that a URDF with rounded joint rotations names them as the exact one does.
_NAME_DIGITS = 4


def _format_coefficient(value: float) -> str:
    return f"{abs(value):.{_NAME_DIGITS}g}"


def _expression(kept: str, deps: list[tuple[float, str]]) -> str:
    parts = [kept]
    for coef, name in deps:
        sign = "-" if coef < 0 else "+"
        parts.append(f"{sign} {_format_coefficient(coef)}*{name}")
    return " ".join(parts)


# Base parameters are a pure function of the (immutable) robot and the options; they cost a few
# hundred regressor evaluations and a QR, so each robot object keeps the ones asked for.
_CACHE: weakref.WeakKeyDictionary[Robot, dict[tuple, BaseParameters]] = weakref.WeakKeyDictionary()


def base_parameters(
    robot: Robot,
    model: Model = "wrench",
    *,
    axes: Sequence[str] | None = None,
    known: Mapping[str, float] | None = None,
    n_samples: int = 300,
    seed: int = 0,
    tol: float = 1e-8,
    tolerance: float = DEPENDENCE_TOLERANCE,
    gravities: Sequence[ArrayLike] | None = None,
) -> BaseParameters:
    """Compute the base parameters of ``robot`` for one model.

    Parameters
    ----------
    robot : Robot
    model : {"wrench", "torque", "combined", "gravity"}
        Base-wrench rows on the measured axes, joint-torque rows, both stacked, or the static
        base wrench ``G(q)`` on the measured axes (postures).
    axes : sequence of str, optional
        Measured wrench axes (default ``robot.sensor.axes``).
    known : mapping of str to float, optional
        Known standard parameters, e.g. ``{"my1": 0.0}`` (default ``robot.known``).
    n_samples : int
        Number of random states stacked.
    seed : int
        Seed of the random states (the result is deterministic).
    tol : float
        Relative tolerance (to the largest regressor entry) below which a column is zero: its
        parameter is unidentifiable.
    tolerance : float
        Relative dependence tolerance: a column whose part orthogonal to the columns kept
        before it is at most ``tolerance`` times its norm is grouped (dependent), and a
        coefficient of the grouping whose contribution is at most ``tolerance`` times the
        dependent column is dropped. The default (:data:`DEPENDENCE_TOLERANCE`) groups the
        columns of URDFs whose joint rotations are rounded to 4 decimals (``rpy="1.5708 0 0"``,
        dependent to ~1e-5) like those of the exact URDF (~1e-15), while independent columns
        of the bundled robots keep at least ~0.1 of their norm.
    gravities : sequence of array_like (3,), optional
        Gravity vectors in the root frame, m/s² (default: ``robot.gravity``): the regressor is
        stacked under each, so data taken on a base tilted several ways
        (:func:`gravity_vectors`) identify what any of them does.

    Returns
    -------
    BaseParameters

    Raises
    ------
    InputError
        For an unknown model or axis name.
    ParameterError
        For an unknown known-parameter name.
    """
    if model not in ALL_MODELS:
        raise InputError(f"model must be one of {ALL_MODELS}, got {model!r}")
    vectors = gravity_vectors(robot, gravities)
    key = (
        model,
        tuple(tuple(float(x) for x in g) for g in vectors),
        None if axes is None else tuple(axes),
        None if known is None else tuple(sorted((str(k), float(v)) for k, v in known.items())),
        n_samples,
        seed,
        tol,
        tolerance,
    )
    cached = _CACHE.setdefault(robot, {})
    if key not in cached:
        with one_blas_thread():  # a least squares of ~2000 x 50: one thread is the fastest
            cached[key] = _compute(
                robot, model, axes, known, (n_samples, seed), (tol, tolerance), vectors
            )
    return cached[key]


def _compute(
    robot: Robot,
    model: str,
    axes: Sequence[str] | None,
    known: Mapping[str, float] | None,
    sampling: tuple[int, int],
    tolerances: tuple[float, float],
    gravities: Sequence[Array],
) -> BaseParameters:
    tol, tolerance = tolerances
    if not 0.0 < tolerance < 1.0:
        raise InputError(f"tolerance must be in (0, 1), got {tolerance!r}")
    if axes is not None:
        bad = [a for a in axes if a not in WRENCH_AXES]
        if bad:
            raise InputError(f"unknown wrench axes {bad}; expected names from {WRENCH_AXES}")
    known_cols = robot.known_vector(known)
    x = regressor_under(robot, model, _random_states(robot, *sampling), axes, gravities)
    names = robot.param_names
    p = robot.n_params
    scale = np.abs(x).max() or 1.0

    free = [c for c in range(p) if c not in known_cols]
    kind_of = [name.rstrip("0123456789") for name in names]
    order = sorted(free, key=lambda c: (_KIND_PREFERENCE.index(kind_of[c]), c))

    kept: list[int] = []
    basis = np.zeros((x.shape[0], 0))
    for c in order:
        col = x[:, c]
        if np.linalg.norm(col) <= tol * scale:
            continue
        # orthogonalize twice against the kept columns (classical Gram-Schmidt, reorthogonalized)
        resid = col - basis @ (basis.T @ col)
        resid -= basis @ (basis.T @ resid)
        if np.linalg.norm(resid) > tolerance * np.linalg.norm(col):
            kept.append(c)
            basis = np.column_stack([basis, resid / np.linalg.norm(resid)])

    kept_arr = np.array(sorted(kept, key=lambda c: -c), dtype=np.intp)  # tip link first
    dependent = [c for c in free if c not in kept]
    x_kept = x[:, kept_arr]
    if dependent and kept:
        import scipy.linalg  # ~0.15 s: only when computed, not when read from the cache

        k_matrix, *_ = scipy.linalg.lstsq(x_kept, x[:, dependent])
    else:
        k_matrix = np.zeros((len(kept), len(dependent)))
    # A rounded joint rotation (1.5708 for pi/2, off by 3.7e-6 rad) adds coefficients of about
    # the rotation error (times a link length) that contribute within the tolerance: noise.
    kept_norms = np.linalg.norm(x_kept, axis=0)[:, None]
    dep_norms = np.linalg.norm(x[:, dependent], axis=0)[None, :]
    rounding = (np.abs(k_matrix) <= 0.1 * tolerance) & (
        np.abs(k_matrix) * kept_norms <= tolerance * dep_norms
    )
    k_matrix[(np.abs(k_matrix) < 1e-9) | rounding] = 0.0
    matrix = np.zeros((len(kept), p))
    for j, c in enumerate(kept_arr):
        matrix[j, c] = 1.0
    for d_idx, c in enumerate(dependent):
        matrix[:, c] = k_matrix[:, d_idx]
    unident = tuple(names[c] for c in dependent if np.linalg.norm(x[:, c]) <= tol * scale)
    expressions = []
    for j, c in enumerate(kept_arr):
        deps = [(matrix[j, d], names[d]) for d in dependent if matrix[j, d] != 0.0]
        expressions.append(_expression(names[c], deps))
    matrix.setflags(write=False)
    kept_arr.setflags(write=False)
    used_axes = tuple(robot.sensor.axes if axes is None else axes) if model != "torque" else ()
    return BaseParameters(
        robot_name=robot.name,
        model=model,
        axes=used_axes,
        columns=kept_arr,
        matrix=matrix,
        names=tuple(expressions),
        known=MappingProxyType(dict(known_cols)),
        unidentifiable=unident,
        standard_names=names,
    )


def deduce(
    target: BaseParameters, source: BaseParameters, *, tol: float = 1e-8
) -> tuple[Array, float]:
    """Whether and how ``target`` parameters follow from ``source`` ones: ``alpha = T beta``.

    Parameters
    ----------
    target : BaseParameters
        E.g. the torque model's (alpha).
    source : BaseParameters
        E.g. the wrench model's (beta).
    tol : float
        Relative residual below which the deduction is exact.

    Returns
    -------
    T : ndarray, shape (target.n_base, source.n_base)
        Least-squares map with ``target.matrix ~= T @ source.matrix``.
    residual : float
        ``||target.matrix - T source.matrix|| / ||target.matrix||``; near zero (below ``tol``)
        when alpha is deducible from beta.

    Raises
    ------
    InputError
        If the two were computed for different robots or different known parameters.
    """
    if target.standard_names != source.standard_names:
        raise InputError("target and source base parameters belong to different robots")
    if dict(target.known) != dict(source.known):
        raise InputError("target and source base parameters use different known parameters")
    import scipy.linalg

    t, *_ = scipy.linalg.lstsq(source.matrix.T, target.matrix.T)
    t = t.T
    t[np.abs(t) < 1e-12] = 0.0
    norm = np.linalg.norm(target.matrix) or 1.0
    residual = float(np.linalg.norm(target.matrix - t @ source.matrix) / norm)
    return t, residual
