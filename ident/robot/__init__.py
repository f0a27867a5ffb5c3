"""Robots: descriptions, URDF files and loading by name.

- :mod:`ident.robot.description`: :class:`Robot`, :class:`Joint`, :class:`Sensor` (immutable
  kinematic trees on a base force/torque sensor) and the built-in arms :func:`planar`,
  :func:`planar3`. No I/O.
- :mod:`ident.robot.urdf`: :func:`~ident.robot.urdf.from_urdf`,
  :func:`~ident.robot.urdf.parse_urdf` and :func:`~ident.robot.urdf.to_pinocchio` (imports
  Pinocchio, so it is not loaded here).
- :mod:`ident.robot.parsed`: a parsed URDF as plain data and the robot made of it (what the
  user's cache keeps), and the :func:`~ident.robot.parsed.fingerprint` of a robot. No I/O.
- :mod:`ident.robot.mount`: :class:`RobotMount`, the sensor's pose, sign and axes and the
  gravity vector from the user's words, applied to a description. No I/O.
- :mod:`ident.robot.loader`: :func:`load_robot` by built-in name, bundled URDF or path (a
  URDF's parse cached by its bytes), :func:`read_sensor_file` and :func:`datasets_dir`; above
  the others, imported by none of them.

Examples
--------
>>> from ident.robot import load_robot
>>> load_robot("planar3").n_joints
3
"""

from ident.robot.description import (
    JOINT_KINDS,
    WRENCH_AXES,
    Joint,
    LinkFrame,
    Robot,
    Sensor,
    nominal_or_raise,
    planar,
    planar3,
)
from ident.robot.loader import (
    BUILTIN_ROBOTS,
    bundled_urdfs,
    datasets_dir,
    load_robot,
    read_sensor_file,
)
from ident.robot.mount import RobotMount, matrix_rpy, rpy_matrix, sensor_words

__all__ = [
    "BUILTIN_ROBOTS",
    "JOINT_KINDS",
    "WRENCH_AXES",
    "Joint",
    "LinkFrame",
    "Robot",
    "RobotMount",
    "Sensor",
    "bundled_urdfs",
    "datasets_dir",
    "load_robot",
    "matrix_rpy",
    "nominal_or_raise",
    "planar",
    "planar3",
    "read_sensor_file",
    "rpy_matrix",
    "sensor_words",
]
