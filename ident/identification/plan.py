"""The user's choices (:class:`IdentifyConfig`) and what they settle before the first row
(:class:`Plan`).

The plan needs no log: the method, the estimator's options, the row spec and the
parameterization are fixed by the robot and the :class:`IdentifyConfig`.
That is what lets the logs be read and accumulated anywhere (one process, or the workers of a
cluster) with the same plan; what depends on the logs (their sample spacing, the noise
inflation of the filter) joins at the solve.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ident.errors import InputError, NotExcitedError
from ident.identification.methods import METHODS, Method, method_named
from ident.identification.problem import Problem, make_problem
from ident.identification.rowspec import RowSpec
from ident.identification.words import DEFAULT_METHOD, DEFAULT_SELECT
from ident.robot import Robot

MAX_PATH_POINTS = 2000
"""Points of the recorded path of a recursive estimator (``record_every``)."""


@dataclass(frozen=True, eq=False)
class IdentifyConfig:
    """The user's choices for one identification (:func:`identify`).

    Parameters
    ----------
    method : str
        A name of :data:`~ident.identification.methods.METHODS`: ``ols``, ``wls``,
        ``constrained``, ``gradient``, ``rls``, ``kalman`` (default
        :data:`~ident.identification.words.DEFAULT_METHOD`, as every front end's).
    spec : RowSpec, optional
        How rows are formed (default: causal Butterworth-filtered base-wrench rows).
    known : mapping of str to float, optional
        Known standard parameters (``m3``) or base parameters (``beta6``).
    physical : bool
        Physically consistent standard parameters (implies ``method="constrained"``).
    prior : array_like, shape (10 n,), optional
        Prior standard parameters for the physical fit (e.g. ``robot.nominal``).
    options : mapping, optional
        Estimator options (``gain``, ``forgetting``, ``noise_var``, ``process_noise``,
        ``prior_weight``, ``lower``/``upper``, ``accumulation``; see :attr:`Method.options`).
        Options the method's estimator does not take are ignored.
    robot_spec : str, optional
        How the robot was given, stored in the estimate (default: its name).
    true_params : array_like, shape (10 n,), optional
        True standard parameters (simulated data): stored as ``true_values`` for reports.
    log_names : sequence of str, optional
        Names of the logs for the data summary.
    log_gravity : sequence of array_like (3,), optional
        The gravity vector of each log in the root frame, m/s², in the logs' order (None
        entries: the robot's): logs of postures on a base tilted several ways. The base
        parameters are those the logs identify together.
    select : {"cv", "none"}
        ``cv`` (default :data:`~ident.identification.words.DEFAULT_SELECT`): the torque and
        combined models' options left at their defaults (friction shape and offset,
        armature, the default filter's corner) chosen by cross-validation over contiguous
        time blocks of the logs (:mod:`~ident.identification.selection`); ``none``: as given.
    progress : callable, optional
        ``progress(samples_done, samples_total)`` after every chunk.
    """

    method: str = DEFAULT_METHOD
    spec: RowSpec | None = None
    known: Mapping[str, float] | None = None
    physical: bool = False
    prior: ArrayLike | None = None
    options: Mapping[str, Any] | None = None
    robot_spec: str | None = None
    true_params: ArrayLike | None = None
    log_names: Sequence[str] | None = None
    log_gravity: Sequence[ArrayLike | None] | None = None
    select: str = DEFAULT_SELECT
    progress: Callable[[int, int], None] | None = None


class Plan(NamedTuple):
    """The method, the estimator's options, the rows and the parameterization of one run.

    Attributes
    ----------
    method : Method
        After ``physical`` (the constrained method in place of a batch one).
    options : dict
        The estimator's options from the config (the log-dependent ones join at the solve:
        :func:`solve_options`).
    spec : RowSpec
    problem : Problem
    n_groups : int
        Row groups (measured axes and/or joint torques).
    """

    method: Method
    options: dict[str, Any]
    spec: RowSpec
    problem: Problem
    n_groups: int


def make_plan(robot: Robot, config: Any) -> Plan:  # an IdentifyConfig (batch imports plan)
    """The plan of ``config`` for ``robot``.

    Raises
    ------
    InputError
        On an unknown method, a recursive method with ``physical``.
    ParameterError, NotExcitedError
        On unknown known-parameter names, or a model with no identifiable parameter.
    """
    method = method_named(config.method)
    options = dict(config.options or {})
    if config.physical:
        method = _physical(method, options)
    spec = config.spec or RowSpec()
    gravities = log_gravities(robot, config)
    problem = make_problem(robot, spec, config.known, gravities)
    check_identifiable(problem)
    if "physical" in method.options:
        options["physical"] = config.physical
        if config.prior is not None:
            options["prior"] = np.asarray(config.prior, dtype=float)
    return Plan(method, options, spec, problem, len(spec.group_names(robot)))


def check_identifiable(problem: Problem) -> None:
    """Raise :class:`NotExcitedError` when no parameter of the problem's model is identifiable."""
    if problem.base.n_base:
        return
    robot, spec = problem.robot, problem.spec
    if spec.static:
        message = (
            f"no gravity parameter is identifiable under gravity "
            f"{[float(g) for g in robot.gravity]}: add postures on a tilted base (a gravity "
            f"per log, --log-gravity); the weight never acts on the measured axes "
            f"{robot.sensor.axes}"
        )
    else:
        message = (
            f"no parameter of the {spec.model} model is identifiable from the measured axes "
            f"{robot.sensor.axes}"
        )
    raise NotExcitedError(message, rank=0, n_params=0)


def log_gravities(robot: Robot, config: Any) -> list[Any] | None:
    """The gravity vector of every log (``config.log_gravity``), None: the robot's for all.

    Raises
    ------
    InputError
        On a vector that is not three finite numbers.
    """
    if not config.log_gravity:
        return None
    out = []
    for g in config.log_gravity:
        v = np.asarray(robot.gravity if g is None else g, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise InputError(f"a log's gravity must be 3 finite numbers (m/s²), got {g!r}")
        out.append(v)
    return out


def robot_under(robot: Robot, gravity: Any) -> Robot:
    """``robot`` under ``gravity`` (3,), m/s² (``robot`` itself when it is its own or None)."""
    if gravity is None or np.array_equal(gravity, robot.gravity):
        return robot
    return robot.replace(gravity=np.asarray(gravity, dtype=float))


def solve_options(plan: Plan, inflation: float, total: int) -> dict[str, Any]:
    """The estimator's options once the logs are known.

    ``inflation`` is the filter's noise-variance factor at the logs' sample spacing
    (:meth:`RowSpec.noise_inflation`), ``total`` their number of samples (the recorded path's
    spacing of a recursive method).
    """
    options = dict(plan.options)
    if plan.method.recursive:
        options.setdefault("record_every", max(1, total // MAX_PATH_POINTS))
    if "variance_inflation" in plan.method.options:
        options.setdefault("variance_inflation", inflation)
    return options


def _physical(method: Method, options: dict[str, Any]) -> Method:
    """The method of a physically consistent fit in place of ``method`` (keeps its weighting)."""
    constrained = METHODS["constrained"]
    if method is constrained:
        return method
    if method.recursive:
        raise InputError(f"physical consistency needs a batch method, not {method.name!r}")
    options.setdefault("weighting", method.name)
    return constrained
