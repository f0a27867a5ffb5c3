"""The PD+ feedforward table ``tau_ff = Y_alpha(q_d, dq_d, ddq_d) alpha`` and its formats."""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import FeedforwardError, TrajectoryError
from ident.feedforward.desired import DesiredTrajectory
from ident.feedforward.torque import TorqueModel
from ident.regressors import joint_torque
from ident.robot import Robot

Array = NDArray[np.float64]
CHUNK = 4096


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
