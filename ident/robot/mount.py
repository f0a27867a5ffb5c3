"""How the robot stands on its sensor: the sensor's pose, sign and axes, and gravity.

A :class:`RobotMount` is parsed once from the user's words (the CLI's ``--sensor FILE``,
``--sensor-frame LINK`` and ``--gravity gx,gy,gz``, the HTTP API's and the websocket's
``sensor``, ``sensor_frame`` and ``gravity``) and applied to a :class:`Robot` with
:meth:`RobotMount.apply`, which returns a new description (the given one is not modified).

A sensor description is a mapping (a YAML or JSON file on the command line)::

    xyz: [0.0, 0.0, -0.05]      # origin of the sensor frame in the robot's root frame, m
    rpy: [0.0, 0.0, 3.14159265]  # its orientation, URDF roll-pitch-yaw (rad)
    frame: base                  # or: the pose of this URDF link (instead of xyz / rpy)
    sign: -1                     # -1: the sensor reports the wrench on the robot
    axes: [fx, fy, tz]           # the measured axes

Every key is optional; what is not given keeps the robot's sensor. ``frame`` (or
``--sensor-frame``) takes the pose of a URDF link, as a ``WrenchStamped`` message's
``header.frame_id`` names it: the link must be fixed to the robot's root (the base side of
joint 1), where its pose does not depend on the joint positions.

Examples
--------
>>> from ident.robot import planar3
>>> mount = RobotMount.parse(sensor={"xyz": [0, 0, -0.1], "sign": -1}, gravity="0,-9.81,0")
>>> robot = mount.apply(planar3())
>>> robot.sensor.translation.tolist(), robot.sensor.sign, robot.gravity.tolist()
([0.0, 0.0, -0.1], -1, [0.0, -9.81, 0.0])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.robot.description import WRENCH_AXES, Robot

SENSOR_KEYS: tuple[str, ...] = ("xyz", "rpy", "frame", "sign", "axes")
"""The keys of a sensor description."""


def rpy_matrix(rpy: Sequence[float]) -> NDArray[np.float64]:
    """The rotation of URDF roll-pitch-yaw angles (rad): ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(rotation: Any) -> tuple[float, float, float]:
    """The URDF roll-pitch-yaw angles (rad) of a rotation matrix, the inverse of
    :func:`rpy_matrix` (pitch in [-pi/2, pi/2]; at pitch +-pi/2 the roll is 0).

    >>> [round(a, 6) for a in matrix_rpy(rpy_matrix([0.1, -0.2, 3.0]))]
    [0.1, -0.2, 3.0]
    """
    m = np.asarray(rotation, dtype=float)
    pitch = float(np.arctan2(-m[2, 0], np.hypot(m[0, 0], m[1, 0])))
    if np.hypot(m[0, 0], m[1, 0]) < 1e-12:  # gimbal lock: yaw takes the whole turn
        return 0.0, pitch, float(np.arctan2(-m[0, 1], m[1, 1]))
    return float(np.arctan2(m[2, 1], m[2, 2])), pitch, float(np.arctan2(m[1, 0], m[0, 0]))


def sensor_words(sensor: Any) -> dict[str, Any]:
    """A :class:`~ident.robot.description.Sensor` as the one sensor description (the keys of
    ``--sensor FILE``, the HTTP API's and the websocket's ``sensor``): ``xyz``, ``rpy``,
    ``sign``, ``axes``, JSON-ready. :meth:`RobotMount.parse` of it gives the sensor back.

    >>> from ident.robot import planar3
    >>> sensor_words(planar3().sensor)
    {'xyz': [0.0, 0.0, 0.0], 'rpy': [0.0, 0.0, 0.0], 'sign': 1, 'axes': ['fx', 'fy', 'tz']}
    """
    xyz = [float(v) + 0.0 for v in np.asarray(sensor.translation, dtype=float)]
    rpy = [a + 0.0 for a in matrix_rpy(sensor.rotation)]  # + 0.0: no -0.0 in the JSON
    return {"xyz": xyz, "rpy": rpy, "sign": int(sensor.sign), "axes": list(sensor.axes)}


def _vector(value: Any, what: str) -> tuple[float, float, float]:
    if isinstance(value, str):
        value = [v for v in value.replace(",", " ").split() if v]
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be three numbers, got {value!r}") from None
    if len(out) != 3 or not all(np.isfinite(out)):
        raise InputError(f"{what} must be three finite numbers, got {value!r}")
    return out  # type: ignore[return-value]


def _axes(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [v for v in value.replace(",", " ").split() if v]
    if not isinstance(value, Sequence) or not value:
        raise InputError(f"sensor axes must be a list of names from {WRENCH_AXES}, got {value!r}")
    axes = tuple(str(a).strip().lower() for a in value)
    unknown = [a for a in axes if a not in WRENCH_AXES]
    if unknown or len(set(axes)) != len(axes):
        raise InputError(f"sensor axes must be distinct names from {WRENCH_AXES}, got {value!r}")
    return axes


@dataclass(frozen=True)
class RobotMount:
    """The sensor's pose, sign and axes and the gravity vector, as the user gave them.

    Parameters
    ----------
    xyz : (float, float, float), optional
        Sensor origin in the root frame, m.
    rpy : (float, float, float), optional
        Sensor orientation in the root frame (URDF roll-pitch-yaw), rad.
    frame : str, optional
        A URDF link fixed to the root whose frame is the sensor frame (instead of xyz/rpy).
    sign : {+1, -1}, optional
    axes : tuple of str, optional
        Measured axes.
    gravity : (float, float, float), optional
        Gravity in the root frame, m/s² (a tilted or wall mount).

    A field left None keeps the robot's value.
    """

    xyz: tuple[float, float, float] | None = None
    rpy: tuple[float, float, float] | None = None
    frame: str | None = None
    sign: int | None = None
    axes: tuple[str, ...] | None = None
    gravity: tuple[float, float, float] | None = None

    @classmethod
    def parse(
        cls,
        *,
        sensor: Mapping[str, Any] | None = None,
        sensor_frame: str | None = None,
        gravity: str | Sequence[float] | None = None,
    ) -> RobotMount:
        """The mount from the user's words.

        Parameters
        ----------
        sensor : mapping, optional
            A sensor description (the keys :data:`SENSOR_KEYS`; the module documentation).
        sensor_frame : str, optional
            A link fixed to the root whose frame is the sensor frame (``--sensor-frame``).
        gravity : str or sequence of float, optional
            ``"gx,gy,gz"`` or three numbers, m/s².

        Raises
        ------
        InputError
            On unknown keys, values that are not numbers, a sign other than ±1, unknown axes, or
            a pose given twice (``xyz``/``rpy`` and a frame).
        """
        sensor = dict(sensor or {})
        unknown = sorted(set(sensor) - set(SENSOR_KEYS))
        if unknown:
            raise InputError(f"sensor: unknown keys {unknown}; expected some of {SENSOR_KEYS}")
        frame = sensor.get("frame")
        if sensor_frame is not None and frame is not None and str(frame) != sensor_frame:
            raise InputError(
                f"the sensor frame is given twice: --sensor-frame {sensor_frame!r} and frame "
                f"{frame!r} in the sensor description"
            )
        frame = sensor_frame if sensor_frame is not None else frame
        if frame is not None and ("xyz" in sensor or "rpy" in sensor):
            raise InputError(
                f"the sensor pose is given twice: the frame of link {frame!r} and xyz/rpy; give "
                "one of them"
            )
        sign = sensor.get("sign")
        if sign is not None and sign not in (1, -1, "1", "-1", "+1"):
            raise InputError(f"sensor sign must be +1 or -1, got {sign!r}")
        return cls(
            xyz=None if "xyz" not in sensor else _vector(sensor["xyz"], "sensor xyz"),
            rpy=None if "rpy" not in sensor else _vector(sensor["rpy"], "sensor rpy"),
            frame=None if frame is None else str(frame),
            sign=None if sign is None else int(sign),
            axes=None if "axes" not in sensor else _axes(sensor["axes"]),
            gravity=None if gravity is None else _vector(gravity, "gravity"),
        )

    @property
    def is_default(self) -> bool:
        """Whether the mount changes nothing."""
        return self == RobotMount()

    @property
    def words(self) -> dict[str, Any]:
        """The mount as the words :meth:`parse` takes (``sensor``, ``gravity``), JSON-ready."""
        sensor = {
            key: list(value) if isinstance(value, tuple) else value
            for key in SENSOR_KEYS
            if (value := getattr(self, key)) is not None
        }
        out: dict[str, Any] = {"sensor": sensor} if sensor else {}
        if self.gravity is not None:
            out["gravity"] = list(self.gravity)
        return out

    def apply(self, robot: Robot) -> Robot:
        """``robot`` with this sensor and gravity (a new description; ``robot`` is unchanged).

        Raises
        ------
        RobotError
            If ``frame`` is not a link of the robot, or not fixed to its root.
        InputError
            If the resulting sensor is invalid.
        """
        if self.is_default:
            return robot
        sensor = robot.sensor
        changes: dict[str, Any] = {}
        if self.frame is not None:
            link = robot.fixed_frame(self.frame)
            changes.update(rotation=link.rotation, translation=link.translation)
        if self.xyz is not None:
            changes["translation"] = np.array(self.xyz)
        if self.rpy is not None:
            changes["rotation"] = rpy_matrix(self.rpy)
        if self.sign is not None:
            changes["sign"] = self.sign
        if self.axes is not None:
            changes["axes"] = self.axes
        robot_changes: dict[str, Any] = {}
        if changes:
            robot_changes["sensor"] = sensor.replace(**changes)
        if self.gravity is not None:
            robot_changes["gravity"] = np.array(self.gravity)
        return robot.replace(**robot_changes)
