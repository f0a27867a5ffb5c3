"""A URDF robot as plain data: what Pinocchio's parse yields, before it becomes a :class:`Robot`.

:func:`ident.robot.urdf.parse_urdf` (Pinocchio) returns a :class:`ParsedUrdf` of lists,
strings and floats, and :func:`robot_from_parsed` (numpy only) builds the robot from it. The
robot loader keeps the parsed data in the user's cache (:mod:`ident.diskcache`, keyed by the
file's bytes), so a cached URDF is read without importing Pinocchio, and both ways build the
robot from the same numbers: the same robot to the last bit. No I/O here.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import TypedDict

import numpy as np

from ident.robot.description import Joint, LinkFrame, Robot, Sensor


class ParsedJoint(TypedDict):
    """One joint as :class:`~ident.robot.description.Joint` takes it (arrays as nested lists)."""

    name: str
    kind: str
    parent: int
    rotation: list[list[float]]
    translation: list[float]
    axis: list[float]
    lower: float
    upper: float
    velocity: float
    effort: float


class ParsedFrame(TypedDict):
    """One link frame as :class:`~ident.robot.description.LinkFrame` takes it."""

    rotation: list[list[float]]
    translation: list[float]
    joint: int


class ParsedUrdf(TypedDict):
    """A URDF's robot: name, joints (parents first), nominal parameters (10 per link), links,
    and every link frame (fixed-joint children included) by name."""

    name: str
    joints: list[ParsedJoint]
    nominal: list[float]
    link_names: list[str]
    frames: dict[str, ParsedFrame]


def robot_from_parsed(
    parsed: ParsedUrdf,
    *,
    sensor: Sensor | None = None,
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    name: str | None = None,
) -> Robot:
    """The :class:`Robot` of a parsed URDF (arguments as :func:`ident.robot.urdf.from_urdf`).

    Raises
    ------
    RobotError, KeyError, TypeError, ValueError
        When ``parsed`` is not a parsed URDF (a damaged cache entry, say).
    """
    joints = tuple(
        Joint(
            name=str(j["name"]),
            kind=str(j["kind"]),
            parent=int(j["parent"]),
            rotation=np.array(j["rotation"], dtype=float),
            translation=np.array(j["translation"], dtype=float),
            axis=np.array(j["axis"], dtype=float),
            lower=float(j["lower"]),
            upper=float(j["upper"]),
            velocity=float(j["velocity"]),
            effort=float(j["effort"]),
        )
        for j in parsed["joints"]
    )
    frames = {
        str(link): LinkFrame(
            np.array(f["rotation"], dtype=float),
            np.array(f["translation"], dtype=float),
            int(f["joint"]),
        )
        for link, f in parsed["frames"].items()
    }
    return Robot(
        frames=frames,
        name=name or str(parsed["name"]),
        joints=joints,
        gravity=gravity,
        sensor=sensor or Sensor(),
        nominal=np.array(parsed["nominal"], dtype=float),
        link_names=tuple(str(n) for n in parsed["link_names"]),
    )


def fingerprint(robot: Robot) -> bytes:
    """SHA-256 of everything that describes ``robot`` (kinematics, sensor, gravity, nominal and
    known values, names): equal for equal descriptions, bit for bit."""
    digest = hashlib.sha256()

    def put(*values) -> None:
        for value in values:
            if isinstance(value, np.ndarray):
                data = np.ascontiguousarray(value, dtype=np.float64).tobytes()
            else:
                data = repr(value).encode()
            digest.update(len(data).to_bytes(8, "little"))
            digest.update(data)

    put(robot.name, robot.n_joints, robot.link_names, robot.gravity)
    for j in robot.joints:
        put(j.name, j.kind, j.parent, j.rotation, j.translation, j.axis)
        put(j.lower, j.upper, j.velocity, j.effort)
    s = robot.sensor
    put(s.rotation, s.translation, s.axes, s.sign)
    put(None if robot.nominal is None else robot.nominal, sorted(robot.known.items()))
    return digest.digest()


def layout_fingerprint(robot: Robot) -> str:
    """SHA-256 (hex) of what makes ``robot`` the robot of an estimate: its kinematics (joint
    names, kinds, parents, placements, axes) and its parameter layout (ten standard parameters
    per moving link).

    Unlike :func:`fingerprint`, the name, the sensor, the gravity, the limits, the nominal
    inertials and the known values are left out: the sensor and gravity are choices of the
    identification (recorded in the estimate on their own), a URDF with other inertials (one
    ``ident export-urdf`` wrote) is still the robot the estimate belongs to, and known values
    are the estimate's own (``Estimate.known``).
    """
    digest = hashlib.sha256(b"ident robot layout 1")

    def put(*values) -> None:
        for value in values:
            if isinstance(value, np.ndarray):
                data = np.ascontiguousarray(value, dtype=np.float64).tobytes()
            else:
                data = repr(value).encode()
            digest.update(len(data).to_bytes(8, "little"))
            digest.update(data)

    put(robot.n_joints, robot.n_params)
    for j in robot.joints:
        put(j.name, j.kind, j.parent, j.rotation, j.translation, j.axis)
    return digest.hexdigest()
