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

import sys
import types

from ident.feedforward.desired import (
    TRAJECTORY_KINDS,
    DesiredTrajectory,
    desired_from_words,
    order_table_columns,
    paper_trajectory,
    parse_trajectory_spec,
    quintic_trajectory,
    read_table_csv,
    sampled_trajectory,
    table_trajectory,
    trajectory_from_file,
    trajectory_words,
)
from ident.feedforward.table import FeedforwardTable, feedforward_table
from ident.feedforward.torque import (
    DEDUCE_TOL,
    TorqueModel,
    torque_model_from_estimate,
    torque_model_from_standard,
    torque_model_from_wrench,
)

__all__ = [
    "DEDUCE_TOL",
    "TRAJECTORY_KINDS",
    "DesiredTrajectory",
    "FeedforwardTable",
    "TorqueModel",
    "desired_from_words",
    "feedforward_table",
    "order_table_columns",
    "paper_trajectory",
    "parse_trajectory_spec",
    "quintic_trajectory",
    "read_table_csv",
    "sampled_trajectory",
    "table_trajectory",
    "torque_model_from_estimate",
    "torque_model_from_standard",
    "torque_model_from_wrench",
    "trajectory_from_file",
    "trajectory_words",
]


class _CallableModule(types.ModuleType):
    """This package, callable: ``ident.feedforward(estimate, robot, trajectory)`` is
    :func:`ident.feedforward.of_estimate.feedforward` (the Python API's function of the name)."""

    def __call__(self, estimate, robot=None, trajectory="paper", *, rate=None):
        from ident.feedforward.of_estimate import feedforward

        return feedforward(estimate, robot, trajectory, rate=rate)


sys.modules[__name__].__class__ = _CallableModule
