"""``ident.feedforward(estimate, robot, trajectory)``: the table of an estimate in one call.

The package :mod:`ident.feedforward` is callable (it calls :func:`feedforward`), so that the
top-level ``ident.feedforward`` is both the package and the Python API's function.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ident._coerce import as_estimate, estimate_robot
from ident.feedforward.desired import (
    DesiredTrajectory,
    parse_trajectory_spec,
    trajectory_from_file,
)
from ident.feedforward.table import FeedforwardTable, feedforward_table
from ident.feedforward.torque import torque_model_from_estimate


def feedforward(
    estimate: Any, robot: Any = None, trajectory: Any = "paper", *, rate: float | None = None
) -> FeedforwardTable:
    """The PD+ feedforward table of ``estimate`` along ``trajectory`` (``ident feedforward``).

    Parameters
    ----------
    estimate : Estimate, its JSON or a path to it
        Of the wrench model (or one from which the torque model follows).
    robot : str, path, Robot or None
        None: the estimate's robot.
    trajectory : str, path or DesiredTrajectory
        ``"paper[:REPEATS]"``, ``"quintic:Q0:Q1:DURATION"``, a CSV of ``t`` and the joint
        positions, or a trajectory.
    rate : float, optional
        Sample rate, Hz (default 1000; a CSV keeps its times).

    Returns
    -------
    FeedforwardTable
        ``.tau_ff``; ``.to_csv()``, ``.to_dict()``.
    """
    estimate = as_estimate(estimate)
    rob = estimate_robot(estimate, robot)
    if isinstance(trajectory, DesiredTrajectory):
        desired = trajectory
    elif Path(str(trajectory)).suffix.lower() in (".csv", ".yaml", ".yml"):
        # a trajectory file of ident excite (q, dq, ddq as written) or a positions table
        desired = trajectory_from_file(trajectory, rob, rate=rate)
    else:
        desired = parse_trajectory_spec(str(trajectory), rob.n_joints, rate=rate or 1000.0)
    return feedforward_table(rob, torque_model_from_estimate(estimate, rob), desired)
