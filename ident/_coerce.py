"""What the Python API (:mod:`ident.api`) takes in several forms, made into one.

A robot as a :class:`~ident.robot.Robot`, a built-in name or a URDF path (with the mount
words of ``ident identify``); an estimate as an :class:`~ident.estimation.Estimate`, its JSON
text or dict, or a path to it. Private to ``ident`` (the API modules below ``ident.api`` use it
too, so that they need not import it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ident.errors import InputError, RobotError


def as_robot(robot: Any, mount: Mapping[str, Any] | None = None) -> Any:
    """A :class:`~ident.robot.Robot` from a robot or its spec, with the mount words applied
    (``sensor``: a mapping or a YAML/JSON file; ``sensor_frame``; ``gravity``)."""
    from ident.robot import Robot, RobotMount, load_robot, read_sensor_file

    if not isinstance(robot, Robot):
        if not isinstance(robot, str | os.PathLike):
            raise RobotError(
                f"robot must be a Robot, a robot name or a URDF path, got {type(robot).__name__}"
            )
        robot = load_robot(robot)
    words = {k: v for k, v in (mount or {}).items() if v is not None}
    if not words:
        return robot
    sensor = words.get("sensor")
    if isinstance(sensor, str | os.PathLike):
        words["sensor"] = read_sensor_file(Path(sensor))
    return RobotMount.parse(**words).apply(robot)


def as_estimate(estimate: Any) -> Any:
    """An :class:`~ident.estimation.Estimate` from one, its JSON text or dict, or a path."""
    from ident.estimation.estimate import Estimate

    if isinstance(estimate, Estimate):
        return estimate
    if isinstance(estimate, Mapping):
        return Estimate.from_dict(estimate)
    if isinstance(estimate, str | os.PathLike):
        return Estimate.from_json(estimate)
    raise InputError(
        f"estimate must be an Estimate, its JSON or a path to it, got {type(estimate).__name__}"
    )


def estimate_robot(estimate: Any, robot: Any) -> Any:
    """``robot`` as a robot; None: the estimate's (``estimate.robot`` loaded again). A robot
    named here (None, a name or a path) gets the sensor and gravity the estimate records; a
    :class:`~ident.robot.Robot` is used as it is. Either must have the recorded fingerprint."""
    from ident.identification.provenance import check_robot, recorded_robot
    from ident.robot import Robot

    if isinstance(robot, Robot):
        check_robot(estimate, robot)
        return robot
    loaded = as_robot(estimate.robot if robot is None else robot)
    check_robot(estimate, loaded, given=None if robot is None else str(robot))
    return recorded_robot(loaded, estimate)
