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
        ``constrained``, ``gradient``, ``rls``, ``kalman``.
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
    progress : callable, optional
        ``progress(samples_done, samples_total)`` after every chunk.
    """

    method: str = "ols"
    spec: RowSpec | None = None
    known: Mapping[str, float] | None = None
    physical: bool = False
    prior: ArrayLike | None = None
    options: Mapping[str, Any] | None = None
    robot_spec: str | None = None
    true_params: ArrayLike | None = None
    log_names: Sequence[str] | None = None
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
    problem = make_problem(robot, spec, config.known)
    if problem.base.n_base == 0:
        raise NotExcitedError(
            f"no parameter of the model is identifiable from the measured axes {robot.sensor.axes}",
            rank=0,
            n_params=0,
        )
    if "physical" in method.options:
        options["physical"] = config.physical
        if config.prior is not None:
            options["prior"] = np.asarray(config.prior, dtype=float)
    return Plan(method, options, spec, problem, len(spec.group_names(robot)))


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
