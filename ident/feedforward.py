"""PD+ feedforward tables from an estimate: ``tau_ff = M^ ddq_d + C^ dq_d + G^``.

The PD+ law (the paper's Eq. 11) is ``tau = M^ ddq_d + C^ dq_d + G^ - Kp e - Kd de``; its
model part, evaluated along the desired trajectory (``q = q_d``, ``dq = dq_d``), is a table
that a controller can play back. It is linear in the torque-model base parameters alpha::

    tau_ff = Y(q_d, dq_d, ddq_d) pi = Y_alpha alpha + Y_known pi_known

An estimate from the base wrench holds the wrench-model base parameters beta; alpha follows
from them when ``alpha = T beta`` (:func:`ident.baseparams.deduce`), which holds for the
paper's arm and most fixed-base robots measured on all six axes. When it does not hold
(the sensor misses torque directions that the joints feel), the table cannot be computed and
:class:`~ident.errors.FeedforwardError` says which parameters are missing.

Examples
--------
>>> import numpy as np
>>> from ident.robot import planar3
>>> robot = planar3()
>>> model = torque_model_from_standard(robot, robot.nominal)
>>> traj = quintic_trajectory([0, 0, 0], [1, 1, 1], 3.0, rate=100.0)
>>> table = feedforward_table(robot, model, traj)
>>> table.tau_ff.shape
(301, 3)
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.baseparams import BaseParameters, base_parameters, deduce
from ident.errors import FeedforwardError, InputError, TrajectoryError
from ident.regressors import joint_torque
from ident.robot import Robot

Array = NDArray[np.float64]
CHUNK = 4096
DEDUCE_TOL = 1e-6


# -- desired trajectories ------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DesiredTrajectory:
    """Desired motion sampled in time.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s, strictly increasing.
    q, dq, ddq : ndarray, shape (N, n)
        Desired position (rad or m), velocity (/s) and acceleration (/s²).
    """

    t: Array
    q: Array
    dq: Array
    ddq: Array

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise TrajectoryError(f"t must have shape (N,) with N >= 1, got {t.shape!r}")
        arrays = {}
        for name in ("q", "dq", "ddq"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[0] != t.size:
                raise TrajectoryError(f"{name} must have shape ({t.size}, n), got {a.shape!r}")
            arrays[name] = a
        if len({a.shape for a in arrays.values()}) != 1:
            raise TrajectoryError("q, dq and ddq must have the same shape")
        for name, a in [("t", t), *arrays.items()]:
            if not np.all(np.isfinite(a)):
                raise TrajectoryError(f"desired {name} has NaN or infinite values")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise TrajectoryError("t must be strictly increasing")
        for name, a in [("t", t), *arrays.items()]:
            a = np.array(a)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]


def _times(duration: float, rate: float) -> Array:
    if not np.isfinite(rate) or rate <= 0:
        raise TrajectoryError(f"rate must be a positive number of Hz, got {rate!r}")
    if not np.isfinite(duration) or duration <= 0:
        raise TrajectoryError(f"duration must be positive, got {duration!r}")
    n = int(np.floor(duration * rate + 1e-9)) + 1
    if n > 10_000_000:
        raise TrajectoryError(
            f"{n} samples ({duration} s at {rate} Hz) is too many; lower the rate"
        )
    return np.arange(n) / rate


def quintic_trajectory(
    q0: ArrayLike, q1: ArrayLike, duration: float, *, rate: float = 1000.0
) -> DesiredTrajectory:
    """The quintic of Eq. 22 from ``q0`` to ``q1`` in ``duration`` s, at rest at both ends.

    Parameters
    ----------
    q0, q1 : array_like, shape (n,)
        Start and end positions, rad or m.
    duration : float
        s.
    rate : float
        Sample rate, Hz.
    """
    from ident.trajectory import quintic

    q0 = np.atleast_1d(np.asarray(q0, dtype=float))
    q1 = np.atleast_1d(np.asarray(q1, dtype=float))
    if q0.shape != q1.shape or q0.ndim != 1:
        raise TrajectoryError(
            f"q0 and q1 must have the same shape (n,), got {q0.shape} and {q1.shape}"
        )
    t = _times(duration, rate)
    q, dq, ddq = quintic(t, duration, q0, q1)
    return DesiredTrajectory(t=t, q=q, dq=dq, ddq=ddq)


def paper_trajectory(
    n_joints: int = 3, *, rate: float = 1000.0, repeats: int = 2
) -> DesiredTrajectory:
    """The paper's maneuver: every joint 0 -> pi/2 in 3 s, back in 3 s, ``repeats`` times."""
    from ident.trajectory import paper_maneuver

    if repeats < 1:
        raise TrajectoryError(f"repeats must be >= 1, got {repeats}")
    maneuver = paper_maneuver(n_joints, repeats=repeats)
    t = maneuver.start + _times(maneuver.duration, rate)
    q, dq, ddq = maneuver.evaluate(t)
    return DesiredTrajectory(t=t, q=q, dq=dq, ddq=ddq)


def table_trajectory(t: ArrayLike, q: ArrayLike, *, rate: float | None = None) -> DesiredTrajectory:
    """Desired positions from a table, differentiated smoothly.

    A quintic interpolating spline (``scipy.interpolate.make_interp_spline``, k = 5) passes
    through every sample and has continuous acceleration; it reproduces polynomials up to
    degree 5 exactly, so a sampled quintic gives back its analytic velocity and acceleration.

    Parameters
    ----------
    t : array_like, shape (N,)
        Times, s, strictly increasing, N >= 6.
    q : array_like, shape (N, n)
        Desired positions.
    rate : float, optional
        Resample at this rate, Hz (default: keep the table's times).
    """
    from scipy.interpolate import make_interp_spline

    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.size:
        raise TrajectoryError(f"a table needs t (N,) and q (N, n), got {t.shape} and {q.shape}")
    if t.size < 6:
        raise TrajectoryError(f"a table needs at least 6 samples to differentiate, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise TrajectoryError("the table has NaN or infinite values")
    if np.any(np.diff(t) <= 0):
        raise TrajectoryError("the table's times must be strictly increasing")
    spline = make_interp_spline(t, q, k=5)
    times = t if rate is None else t[0] + _times(t[-1] - t[0], rate)
    return DesiredTrajectory(t=times, q=spline(times), dq=spline(times, 1), ddq=spline(times, 2))


def read_table_csv(text: str) -> tuple[Array, Array, list[str]]:
    """Parse a CSV of desired positions: a ``t`` column then one column per joint.

    Returns ``t (N,)``, ``q (N, n)`` and the joint column names.
    """
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise TrajectoryError("the trajectory table needs a header line and at least one row")
    header = [h.strip() for h in rows[0]]
    if not header or header[0].lower() not in ("t", "time", "time_s"):
        raise TrajectoryError(
            f"the first column of the trajectory table must be 't', got {header[:1]}"
        )
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:]])
    except ValueError as exc:
        raise TrajectoryError(f"the trajectory table has a non-numeric cell: {exc}") from None
    if data.ndim != 2 or data.shape[1] != len(header) or len(header) < 2:
        raise TrajectoryError(f"every row must have {len(header)} columns like the header")
    return data[:, 0], data[:, 1:], header[1:]


# -- torque-model parameters -----------------------------------------------------------------------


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
    robot: Robot, estimate: Any, *, tol: float = DEDUCE_TOL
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
    """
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


# -- the table ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FeedforwardTable:
    """A PD+ feedforward table along a desired trajectory.

    Attributes
    ----------
    joint_names : tuple of str
    t : ndarray, shape (N,)
        s.
    q_d, dq_d, ddq_d : ndarray, shape (N, n)
    tau_ff : ndarray, shape (N, n)
        ``M^ ddq_d + C^ dq_d + G^`` at ``(q_d, dq_d)``, N·m or N.
    tau_ff_std : ndarray, shape (N, n) or None
        Standard deviation of ``tau_ff`` from the estimate's covariance.
    parameters : dict
        The torque-model parameters used: names, values, source.
    """

    joint_names: tuple[str, ...]
    t: Array
    q_d: Array
    dq_d: Array
    ddq_d: Array
    tau_ff: Array
    tau_ff_std: Array | None
    parameters: dict[str, Any]

    def columns(self) -> list[str]:
        """Column names of the flat table, in order."""
        cols = ["t"]
        for prefix in ("q_d", "dq_d", "ddq_d", "tau_ff") + (
            ("tau_ff_std",) if self.tau_ff_std is not None else ()
        ):
            cols += [f"{prefix}_{j}" for j in self.joint_names]
        return cols

    def matrix(self) -> Array:
        """The flat table, shape (N, len(columns()))."""
        parts = [self.t[:, None], self.q_d, self.dq_d, self.ddq_d, self.tau_ff]
        if self.tau_ff_std is not None:
            parts.append(self.tau_ff_std)
        return np.hstack(parts)

    def to_dict(self) -> dict[str, Any]:
        out = {
            "joint_names": list(self.joint_names),
            "t": self.t.tolist(),
            "q_d": self.q_d.tolist(),
            "dq_d": self.dq_d.tolist(),
            "ddq_d": self.ddq_d.tolist(),
            "tau_ff": self.tau_ff.tolist(),
            "tau_ff_std": None if self.tau_ff_std is None else self.tau_ff_std.tolist(),
            "parameters": self.parameters,
        }
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    def to_csv(self) -> str:
        """CSV text with a header; numbers with 17 significant digits (round-trip exact)."""
        buffer = io.StringIO()
        buffer.write(",".join(self.columns()) + "\n")
        np.savetxt(buffer, self.matrix(), delimiter=",", fmt="%.17g")
        return buffer.getvalue()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FeedforwardTable:
        std = data.get("tau_ff_std")
        return cls(
            joint_names=tuple(data["joint_names"]),
            t=np.asarray(data["t"], dtype=float),
            q_d=np.asarray(data["q_d"], dtype=float),
            dq_d=np.asarray(data["dq_d"], dtype=float),
            ddq_d=np.asarray(data["ddq_d"], dtype=float),
            tau_ff=np.asarray(data["tau_ff"], dtype=float),
            tau_ff_std=None if std is None else np.asarray(std, dtype=float),
            parameters=dict(data.get("parameters", {})),
        )


def feedforward_table(
    robot: Robot, model: TorqueModel, trajectory: DesiredTrajectory
) -> FeedforwardTable:
    """The table ``tau_ff = Y_alpha(q_d, dq_d, ddq_d) alpha + known part`` along ``trajectory``.

    Parameters
    ----------
    robot : Robot
    model : TorqueModel
        From :func:`torque_model_from_estimate`, :func:`torque_model_from_wrench` or
        :func:`torque_model_from_standard`.
    trajectory : DesiredTrajectory
        With ``trajectory.n_joints == robot.n_joints``.
    """
    if trajectory.n_joints != robot.n_joints:
        raise TrajectoryError(
            f"the trajectory has {trajectory.n_joints} joints, robot {robot.name!r} has "
            f"{robot.n_joints}"
        )
    if model.base.standard_names != robot.param_names or model.base.robot_name != robot.name:
        raise FeedforwardError(
            f"the torque model belongs to robot {model.base.robot_name!r}, not {robot.name!r}"
        )
    n_samples, n = trajectory.q.shape
    tau = np.empty((n_samples, n))
    std = np.empty((n_samples, n)) if model.covariance is not None else None
    for start in range(0, n_samples, CHUNK):
        sl = slice(start, start + CHUNK)
        y = joint_torque(robot, trajectory.q[sl], trajectory.dq[sl], trajectory.ddq[sl])
        y_alpha = model.base.regressor(y)
        tau[sl] = y_alpha @ model.values + model.base.known_contribution(y)
        if std is not None:
            var = np.einsum("kia,ab,kib->ki", y_alpha, model.covariance, y_alpha)
            std[sl] = np.sqrt(np.maximum(var, 0.0))
    parameters = {
        "model": "torque",
        "names": list(model.names),
        "values": model.values.tolist(),
        "std": None
        if model.covariance is None
        else np.sqrt(np.maximum(np.diag(model.covariance), 0)).tolist(),
        "source": model.source,
    }
    return FeedforwardTable(
        joint_names=tuple(robot.joint_names),
        t=np.array(trajectory.t),
        q_d=np.array(trajectory.q),
        dq_d=np.array(trajectory.dq),
        ddq_d=np.array(trajectory.ddq),
        tau_ff=tau,
        tau_ff_std=std,
        parameters=parameters,
    )


def parse_trajectory_spec(spec: str, n_joints: int, *, rate: float = 1000.0) -> DesiredTrajectory:
    """A trajectory from the CLI's text form.

    ``paper`` or ``paper:REPEATS``; ``quintic:Q0:Q1:DURATION`` with ``Q0``/``Q1`` one number
    (all joints) or ``n`` comma-separated numbers, e.g. ``quintic:0:1.5708:3`` or
    ``quintic:0,0,0:1,0.5,-1:2``. Files are read by the caller (:func:`read_table_csv`).
    """
    text = spec.strip()
    head, _, rest = text.partition(":")
    if head == "paper":
        repeats = 2
        if rest:
            try:
                repeats = int(rest)
            except ValueError:
                raise TrajectoryError(f"paper:REPEATS needs an integer, got {rest!r}") from None
        return paper_trajectory(n_joints, rate=rate, repeats=repeats)
    if head == "quintic":
        parts = rest.split(":")
        if len(parts) != 3:
            raise TrajectoryError(f"expected quintic:Q0:Q1:DURATION, got {spec!r}")

        def joints(value: str) -> Array:
            try:
                numbers = [float(v) for v in value.split(",")]
            except ValueError:
                raise TrajectoryError(f"not numbers: {value!r} in {spec!r}") from None
            if len(numbers) == 1:
                numbers *= n_joints
            if len(numbers) != n_joints:
                raise TrajectoryError(
                    f"{value!r} has {len(numbers)} values, the robot has {n_joints} joints"
                )
            return np.array(numbers)

        try:
            duration = float(parts[2])
        except ValueError:
            raise TrajectoryError(
                f"DURATION must be a number of seconds, got {parts[2]!r}"
            ) from None
        return quintic_trajectory(joints(parts[0]), joints(parts[1]), duration, rate=rate)
    raise TrajectoryError(
        f"unknown trajectory {spec!r}: expected paper, quintic:Q0:Q1:DURATION or a CSV file"
    )


def order_table_columns(names: Sequence[str], robot: Robot, q: Array) -> Array:
    """Columns of a table's joints in the robot's order (tables may name joints or use q1..qn)."""
    names = list(names)
    if set(names) == set(robot.joint_names):
        return q[:, robot.joint_order(names)]
    if len(names) != robot.n_joints:
        raise TrajectoryError(
            f"the table has {len(names)} joint columns {names}, robot {robot.name!r} has "
            f"{robot.n_joints} joints {list(robot.joint_names)}"
        )
    return q
