"""Robots: descriptions, URDF files and loading by name.

- :mod:`ident.robot.description`: :class:`Robot`, :class:`Joint`, :class:`Sensor` (immutable
  kinematic trees on a base force/torque sensor) and the built-in arms :func:`planar`,
  :func:`planar3`. No I/O.
- :mod:`ident.robot.urdf`: :func:`~ident.robot.urdf.from_urdf`,
  :func:`~ident.robot.urdf.parse_urdf` and :func:`~ident.robot.urdf.to_pinocchio` (imports
  Pinocchio, so it is not loaded here).
- :mod:`ident.robot.parsed`: a parsed URDF as plain data and the robot made of it (what the
  user's cache keeps), and the :func:`~ident.robot.parsed.fingerprint` of a robot. No I/O.
- :mod:`ident.robot.loader`: :func:`load_robot` by built-in name, bundled URDF or path (a
  URDF's parse cached by its bytes), and :func:`datasets_dir`; above both, imported by neither.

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
    Robot,
    Sensor,
    nominal_or_raise,
    planar,
    planar3,
)
from ident.robot.loader import BUILTIN_ROBOTS, bundled_urdfs, datasets_dir, load_robot

__all__ = [
    "BUILTIN_ROBOTS",
    "JOINT_KINDS",
    "WRENCH_AXES",
    "Joint",
    "Robot",
    "Sensor",
    "bundled_urdfs",
    "datasets_dir",
    "load_robot",
    "nominal_or_raise",
    "planar",
    "planar3",
]
