"""Optimized excitation: rest-to-rest Fourier coefficients that make the base parameters stand out.

:func:`design_excitation` starts from the seeded random Fourier series of
:func:`ident.trajectory.fourier_excitation` (the robot's scaled limits, at rest at both
ends) and minimizes the criterion of :mod:`ident.excitation.criterion` (the column-scaled
D-optimal ``-log det(A_s^T A_s) / b``, a smooth surrogate of the condition number) with SLSQP
(:func:`scipy.optimize.minimize`), the limits imposed as linear inequalities on a time grid
(position, velocity, acceleration are linear in the coefficients). The result is checked on
a fine grid and, should it touch a limit between constraint times, shrunk towards its start
per joint, so it is inside the limits at every sample it is checked at.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.baseparams import MODELS
from ident.blas import one_blas_thread
from ident.errors import InputError, TrajectoryError
from ident.excitation.criterion import CriterionValue, ExcitationCriterion
from ident.excitation.limits import JointLimits, grid_constraints
from ident.excitation.optimizer import BudgetSpent, DesignProblem, minimize_slsqp
from ident.excitation.series import RestToRestFourier
from ident.robot import Robot
from ident.trajectory import FourierTrajectory, fourier_excitation

Array = NDArray[np.float64]
Progress = Callable[[int, int, float], None]


@dataclass(frozen=True)
class DesignOptions:
    """How an excitation is designed.

    Parameters
    ----------
    duration : float
        Length of the run, s; a whole number of periods.
    period : float, optional
        Fundamental period, s (default: the duration).
    harmonics : int
        Number of harmonics L per joint (>= 2).
    limits_scale : float
        Fraction of every limit the motion may use, in (0, 1].
    max_acceleration : float or sequence of float, optional
        Acceleration limit, rad/s² (one value or one per joint); none by default.
    start : sequence of float, optional
        Start (and end) posture, rad; default: optimized with the rest.
    seed : int
        Seed of the random start.
    max_iterations : int
        SLSQP iterations at most.
    max_evaluations : int
        Criterion evaluations at most (each: the regressor on the grid, and on ``3 n``
        shifted copies of the motion for the gradient).
    criterion_rate : float
        Sample rate of the criterion's grid, Hz (at least ``20 L`` samples per period).
    constraint_samples : int, optional
        Constraint times per period (default ``50 L``).
    check_rate : float
        Rate of the final check of the limits, Hz (the rate the trajectory is written at).
    """

    duration: float
    period: float | None = None
    harmonics: int = 5
    limits_scale: float = 0.9
    max_acceleration: float | tuple[float, ...] | None = None
    start: tuple[float, ...] | None = None
    seed: int = 0
    max_iterations: int = 100
    max_evaluations: int = 300
    criterion_rate: float = 100.0
    constraint_samples: int | None = None
    check_rate: float = 1000.0

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise TrajectoryError(f"duration must be a finite number > 0 s, got {self.duration!r}")
        period = self.duration if self.period is None else self.period
        if not (period > 0 and math.isfinite(period)):
            raise TrajectoryError(f"period must be a finite number > 0 s, got {period!r}")
        periods = self.duration / period
        if abs(periods - round(periods)) > 1e-9 * max(1.0, periods) or round(periods) < 1:
            raise TrajectoryError(
                f"duration {self.duration:g} s must be a whole number of periods of {period:g} s "
                "(the motion ends at rest only at the end of a period)"
            )
        object.__setattr__(self, "period", float(period))
        for name in ("max_iterations", "max_evaluations"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("criterion_rate", "check_rate"):
            if not getattr(self, name) > 0:
                raise InputError(f"{name} must be > 0 Hz, got {getattr(self, name)!r}")


@dataclass(frozen=True, eq=False)
class ExcitationDesign:
    """An optimized excitation and how it compares with its random start.

    Attributes
    ----------
    robot_name : str
    joint_names : tuple of str
    model : str
    options : DesignOptions
    limits : JointLimits
        The scaled limits the motion respects.
    trajectory : FourierTrajectory
        The optimized motion (``duration`` long, at rest at both ends).
    initial : FourierTrajectory
        The random start: :func:`ident.trajectory.fourier_excitation` with the same period,
        harmonics, limits and seed.
    before, after : CriterionValue
        Criteria of the random start and of the result.
    n_base : int
        Number of base parameters of the model.
    iterations, evaluations : int
        SLSQP iterations and criterion evaluations used.
    message : str
        The optimizer's final message.
    shrink : ndarray, shape (n,)
        Factors the final check applied per joint (1 where the grid constraints sufficed).
    """

    robot_name: str
    joint_names: tuple[str, ...]
    model: str
    options: DesignOptions
    limits: JointLimits
    trajectory: FourierTrajectory
    initial: FourierTrajectory
    before: CriterionValue
    after: CriterionValue
    n_base: int
    iterations: int
    evaluations: int
    message: str
    shrink: Array = field(default_factory=lambda: np.ones(0))

    @property
    def improvement(self) -> float:
        """Condition number of the random start over the result's (> 1: better)."""
        return self.before.condition / self.after.condition

    def summary(self) -> dict[str, Any]:
        """A JSON-ready summary: options, criteria before and after, limits."""
        opts = self.options
        return {
            "robot": self.robot_name,
            "joint_names": list(self.joint_names),
            "model": self.model,
            "n_base": self.n_base,
            "duration": opts.duration,
            "period": opts.period,
            "harmonics": opts.harmonics,
            "seed": opts.seed,
            "limits_scale": opts.limits_scale,
            "criterion": "-log det(A_s^T A_s) / b, A_s the column-scaled base regressor",
            "random_start": self.before.to_dict(),
            "optimized": self.after.to_dict(),
            "condition_number_ratio": self.improvement,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "optimizer_message": self.message,
            "limits": {
                "lower": _plain(self.limits.lower),
                "upper": _plain(self.limits.upper),
                "velocity": _plain(self.limits.velocity),
                "acceleration": _plain(self.limits.acceleration),
            },
            "start_posture": self.trajectory.evaluate(np.zeros(1))[0][0].tolist(),
        }


def _plain(values: Array) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in values]


def _random_start(
    family: RestToRestFourier, limits: JointLimits, options: DesignOptions, n: int
) -> FourierTrajectory:
    traj = fourier_excitation(
        n,
        period=family.period,
        harmonics=family.harmonics,
        duration=options.duration,
        position_limits=limits.ranges(),
        velocity_limits=limits.velocity,
        margin=0.0,
        seed=options.seed,
    )
    z, start = family.free_coefficients(traj)
    if options.start is not None:
        start = np.asarray(options.start, dtype=float)
    return _inside(family, limits, z, start, options).trajectory


@dataclass(frozen=True)
class _Shrunk:
    trajectory: FourierTrajectory
    z: Array
    start: Array
    factors: Array


def _inside(
    family: RestToRestFourier,
    limits: JointLimits,
    z: Array,
    start: Array,
    options: DesignOptions,
) -> _Shrunk:
    """Shrink each joint's motion until it is inside the limits at the check rate's samples.

    About the middle of its range when the start is free (the start moves with the rest),
    about the start when it is given.
    """
    t = np.arange(round(options.duration * options.check_rate) + 1) / options.check_rate
    center = limits.middle() if options.start is None else start
    center = np.where(np.isfinite(limits.lower), center, start)
    factors = np.ones(z.shape[0])
    for _ in range(5):  # one pass suffices; the loop absorbs rounding in the samples
        traj = family.trajectory(z, start, options.duration)
        q, dq, ddq = traj.evaluate(t)
        if limits.inside(q, dq, ddq):
            return _Shrunk(traj, z, start, factors)
        f = limits.shrink_factors(center, q, dq, ddq) * (1 - 1e-12)
        factors = factors * f
        z = z * f[:, None]
        start = center + f * (start - center)
    raise TrajectoryError("could not bring the excitation inside the limits")  # pragma: no cover


def design_excitation(
    robot: Robot,
    model: str = "wrench",
    options: DesignOptions | None = None,
    *,
    progress: Progress | None = None,
    **kwargs: Any,
) -> ExcitationDesign:
    """Design an exciting, limit-respecting, rest-to-rest Fourier trajectory for ``model``.

    Parameters
    ----------
    robot : Robot
        With its position and velocity limits (the URDF's).
    model : {"wrench", "torque", "combined"}
        The model whose base parameters are to be identified.
    options : DesignOptions, optional
        Or its fields as keyword arguments (``duration=10.0, harmonics=5, ...``).
    progress : callable, optional
        ``progress(iteration, max_iterations, criterion)`` after every SLSQP iteration.

    Returns
    -------
    ExcitationDesign

    Raises
    ------
    InputError, TrajectoryError
        On bad options (an unknown model, a duration that is not a whole number of periods,
        a start posture outside the limits).
    NotExcitedError
        If even the random start leaves a base parameter unexcited (too few harmonics or
        grid samples for the number of base parameters).

    Examples
    --------
    >>> from ident.robot import planar3
    >>> d = design_excitation(planar3(), duration=4.0, harmonics=3, max_iterations=20)
    >>> bool(d.after.condition < d.before.condition)
    True
    """
    if model not in MODELS:
        raise InputError(f"model must be one of {MODELS}, got {model!r}")
    options = options if options is not None else DesignOptions(**kwargs)
    with one_blas_thread():  # SLSQP's small dense steps too
        return _design(robot, model, options, progress)


def _design(
    robot: Robot, model: str, options: DesignOptions, progress: Progress | None
) -> ExcitationDesign:
    n = robot.n_joints
    limits = JointLimits.from_robot(
        robot, scale=options.limits_scale, max_acceleration=options.max_acceleration
    )
    if options.start is not None and len(options.start) != n:
        raise TrajectoryError(f"start posture needs {n} values, got {len(options.start)}")
    family = RestToRestFourier(options.period, options.harmonics)
    criterion = ExcitationCriterion(robot, model)
    samples = max(math.ceil(options.criterion_rate * options.period), 20 * options.harmonics)
    maps = family.grid_maps(family.grid(samples))
    cmaps = family.grid_maps(family.grid(options.constraint_samples or 50 * options.harmonics))

    initial = _random_start(family, limits, options, n)
    z0, s0 = family.free_coefficients(initial)
    fixed = None if options.start is None else s0
    constraints = grid_constraints(
        limits,
        cmaps.position,
        cmaps.velocity,
        cmaps.acceleration,
        free_start=fixed is None,
        start=s0,
    )
    problem = DesignProblem(
        criterion, maps, constraints, n, family.n_free, fixed, options.max_evaluations
    )
    x0 = problem.join(z0, s0)
    before = criterion.value(*maps.motion(z0, s0))
    iterations = 0

    def callback(x: Array) -> None:
        nonlocal iterations
        iterations += 1
        if progress is not None:
            progress(iterations, options.max_iterations, problem.best_f)

    try:
        result = minimize_slsqp(problem, x0, constraints, options.max_iterations, callback)
        message = str(result.message)
    except BudgetSpent:
        message = f"evaluation budget of {options.max_evaluations} spent"
    best = problem.best_x if problem.best_x is not None else x0
    z, start = problem.split(best)
    shrunk = _inside(family, limits, z, start, options)
    after = criterion.value(*maps.motion(shrunk.z, shrunk.start))
    if after.log_det > before.log_det:  # never hand back something worse than the start
        shrunk = _Shrunk(initial, z0, s0, np.ones(n))
        after = before
    return ExcitationDesign(
        robot_name=robot.name,
        joint_names=robot.joint_names,
        model=model,
        options=options,
        limits=limits,
        trajectory=shrunk.trajectory,
        initial=initial,
        before=before,
        after=after,
        n_base=criterion.base.n_base,
        iterations=iterations,
        evaluations=problem.evaluations,
        message=message,
        shrink=shrunk.factors,
    )
