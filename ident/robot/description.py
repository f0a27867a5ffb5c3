"""Robot descriptions: immutable kinematic trees with a base force/torque sensor.

A :class:`Robot` is a tree of ``n`` moving links, each attached to its parent by one revolute
or prismatic joint. Link ``i`` has the frame of joint ``i`` (Pinocchio's convention): at
``q = 0`` it sits at ``joint.translation`` in its parent's frame, rotated by
``joint.rotation``; the joint then rotates about, or slides along, ``joint.axis`` (a unit
vector in the joint frame). The root frame B is the frame of link 0, the body between the
sensor and joint 1, which does not move.

Descriptions are never modified by algorithms: they are frozen dataclasses with read-only
arrays, and variants are made with :meth:`Robot.replace`.

Examples
--------
>>> from ident.robot import planar3
>>> robot = planar3()
>>> robot.joint_names
('joint1', 'joint2', 'joint3')
>>> robot.sensor.axes
('fx', 'fy', 'tz')
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.arrays import per_entry
from ident.errors import InputError, ParameterError, RobotError, UnknownJointError
from ident.params import PARAMS_PER_LINK, param_index, param_names

WRENCH_AXES: tuple[str, ...] = ("fx", "fy", "fz", "tx", "ty", "tz")
JOINT_KINDS: tuple[str, ...] = ("revolute", "prismatic")


def _frozen_array(value: ArrayLike, shape: tuple[int, ...], what: str) -> NDArray[np.float64]:
    array = np.array(value, dtype=float)
    if array.shape != shape:
        raise InputError(f"{what} must have shape {shape!r}, got {array.shape!r}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{what} must be finite, got {array!r}")
    array.setflags(write=False)
    return array


def _check_rotation(rotation: NDArray[np.float64], what: str) -> None:
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9) or np.linalg.det(rotation) < 0:
        raise InputError(
            f"{what} must be a rotation matrix (orthonormal, det +1), got {rotation!r}"
        )


@dataclass(frozen=True, eq=False)
class Sensor:
    """A 6-axis force/torque sensor under the robot.

    Parameters
    ----------
    rotation : array_like, shape (3, 3)
        Orientation of the sensor frame S in the root frame B (columns: S's axes in B).
    translation : array_like, shape (3,)
        Origin of S in B, m.
    axes : sequence of str
        The measured axes, a subset of ``("fx", "fy", "fz", "tx", "ty", "tz")`` in that order.
    sign : {+1, -1}
        +1 when the sensor reports the wrench the robot exerts on it (robot-on-sensor, the
        default); -1 when it reports the wrench it exerts on the robot.
    """

    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    translation: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    axes: tuple[str, ...] = WRENCH_AXES
    sign: int = 1

    def __post_init__(self) -> None:
        rotation = _frozen_array(self.rotation, (3, 3), "sensor rotation")
        _check_rotation(rotation, "sensor rotation")
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(
            self, "translation", _frozen_array(self.translation, (3,), "sensor translation")
        )
        axes = tuple(str(a).lower() for a in self.axes)
        unknown = [a for a in axes if a not in WRENCH_AXES]
        if unknown or not axes or len(set(axes)) != len(axes):
            raise InputError(
                f"sensor axes must be distinct names from {WRENCH_AXES}, got {self.axes!r}"
            )
        object.__setattr__(self, "axes", tuple(a for a in WRENCH_AXES if a in axes))
        if self.sign not in (1, -1):
            raise InputError(f"sensor sign must be +1 or -1, got {self.sign!r}")

    @cached_property
    def axis_indices(self) -> NDArray[np.intp]:
        """Indices of the measured axes in ``[Fx, Fy, Fz, Tx, Ty, Tz]``, shape (k,)."""
        return np.array([WRENCH_AXES.index(a) for a in self.axes], dtype=np.intp)

    @cached_property
    def matrix(self) -> NDArray[np.float64]:
        """Map from the root-frame wrench ``F_B`` to the sensor reading, shape (k, 6).

        ``F_S = sign * X_SB^* F_B`` on the measured axes: force ``R^T f``, torque about the
        sensor origin ``R^T (n - p x f)``.
        """
        rt = self.rotation.T
        p = self.translation
        p_hat = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        full = np.zeros((6, 6))
        full[:3, :3] = rt
        full[3:, 3:] = rt
        full[3:, :3] = -rt @ p_hat
        out = self.sign * full[self.axis_indices]
        out.setflags(write=False)
        return out

    def replace(self, **changes) -> Sensor:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, eq=False)
class Joint:
    """One joint and the link it moves.

    Parameters
    ----------
    name : str
    kind : {"revolute", "prismatic"}
    parent : int
        Index of the parent joint, -1 for the root link.
    rotation : array_like, shape (3, 3)
        Orientation of the joint frame in the parent link frame at ``q = 0``.
    translation : array_like, shape (3,)
        Origin of the joint frame in the parent link frame, m.
    axis : array_like, shape (3,)
        Unit joint axis in the joint frame.
    lower, upper : float
        Position limits, rad or m.
    velocity : float
        Velocity limit, rad/s or m/s.
    effort : float
        Torque or force limit, N·m or N.
    """

    name: str
    kind: str
    parent: int
    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    translation: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    axis: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = np.inf
    effort: float = np.inf

    def __post_init__(self) -> None:
        if self.kind not in JOINT_KINDS:
            raise RobotError(
                f"joint {self.name!r}: kind must be one of {JOINT_KINDS}, got {self.kind!r}"
            )
        rotation = _frozen_array(self.rotation, (3, 3), f"joint {self.name!r} rotation")
        _check_rotation(rotation, f"joint {self.name!r} rotation")
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(
            self,
            "translation",
            _frozen_array(self.translation, (3,), f"joint {self.name!r} translation"),
        )
        axis = np.array(self.axis, dtype=float)
        norm = np.linalg.norm(axis) if axis.shape == (3,) else 0.0
        if not np.isfinite(norm) or norm < 1e-12:
            raise RobotError(
                f"joint {self.name!r}: axis must be a non-zero 3-vector, got {self.axis!r}"
            )
        object.__setattr__(self, "axis", _frozen_array(axis / norm, (3,), "axis"))
        lower, upper = float(self.lower), float(self.upper)
        if np.isnan(lower) or np.isnan(upper) or lower > upper:
            raise RobotError(
                f"joint {self.name!r}: limits must satisfy lower <= upper, got [{lower}, {upper}]"
            )
        for what in ("velocity", "effort"):
            value = float(getattr(self, what))
            if not value >= 0:
                raise RobotError(f"joint {self.name!r}: {what} limit must be >= 0, got {value}")


class LinkFrame(NamedTuple):
    """A link frame of the description (a URDF link, fixed-joint children included).

    Attributes
    ----------
    rotation : ndarray, shape (3, 3)
        Orientation of the link frame in the root frame B at ``q = 0``.
    translation : ndarray, shape (3,)
        Origin of the link frame in B at ``q = 0``, m.
    joint : int
        Index of the joint that moves the link, -1 when the link is fixed to the root.
    """

    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]
    joint: int


@dataclass(frozen=True, eq=False)
class Robot:
    """An immutable fixed-base robot standing on a force/torque sensor.

    Parameters
    ----------
    name : str
    joints : sequence of Joint
        Parents come before their children.
    gravity : array_like, shape (3,)
        Gravity acceleration in the root frame, m/s² (default ``[0, 0, -9.81]``).
    sensor : Sensor
    nominal : array_like, shape (10 * n_joints,), optional
        Nominal standard parameters (URDF/CAD or the paper's values), see :mod:`ident.params`.
    known : mapping of str to float
        Standard parameters known a priori (e.g. ``{"my1": 0.0}`` for symmetric links); the
        default of :func:`ident.baseparams.base_parameters`.
    link_names : sequence of str, optional
        Names of the moving links (default: the joint names).
    frames : mapping of str to LinkFrame, optional
        Every link frame of the description by name (a URDF's links, with the ones attached
        by fixed joints), for placing a sensor where a ``frame_id`` names it
        (:meth:`fixed_frame`).
    """

    name: str
    joints: tuple[Joint, ...]
    gravity: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    sensor: Sensor = field(default_factory=Sensor)
    nominal: NDArray[np.float64] | None = None
    known: Mapping[str, float] = field(default_factory=dict)
    link_names: tuple[str, ...] = ()
    frames: Mapping[str, LinkFrame] = field(default_factory=dict)

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        if not joints:
            raise RobotError(f"robot {self.name!r} has no moving joints")
        for i, joint in enumerate(joints):
            if not isinstance(joint, Joint):
                raise RobotError(f"joints[{i}] must be a Joint, got {type(joint).__name__}")
            if not -1 <= joint.parent < i:
                raise RobotError(
                    f"joint {joint.name!r} (index {i}) has parent {joint.parent}: parents must "
                    "come before their children"
                )
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise RobotError(f"joint names must be unique, got {names}")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "gravity", _frozen_array(self.gravity, (3,), "gravity"))
        if self.nominal is not None:
            object.__setattr__(
                self,
                "nominal",
                _frozen_array(self.nominal, (PARAMS_PER_LINK * len(joints),), "nominal"),
            )
        known = {}
        for key, value in dict(self.known).items():
            param_index(key, len(joints))  # raises ParameterError on unknown names
            known[key] = float(value)
        object.__setattr__(self, "known", MappingProxyType(known))
        link_names = tuple(self.link_names) or tuple(names)
        if len(link_names) != len(joints):
            raise RobotError(f"link_names must have {len(joints)} entries, got {len(link_names)}")
        object.__setattr__(self, "link_names", link_names)
        frames = {}
        for frame_name, frame in dict(self.frames).items():
            rotation = _frozen_array(frame[0], (3, 3), f"frame {frame_name!r} rotation")
            translation = _frozen_array(frame[1], (3,), f"frame {frame_name!r} translation")
            if not -1 <= int(frame[2]) < len(joints):
                raise RobotError(f"frame {frame_name!r}: joint {frame[2]} is not a joint index")
            frames[str(frame_name)] = LinkFrame(rotation, translation, int(frame[2]))
        object.__setattr__(self, "frames", MappingProxyType(frames))

    # -- sizes and names -------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of moving joints (= moving links) n."""
        return len(self.joints)

    @property
    def n_params(self) -> int:
        """Number of standard parameters p = 10 n."""
        return PARAMS_PER_LINK * len(self.joints)

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @cached_property
    def param_names(self) -> tuple[str, ...]:
        """Names of the standard parameters, ``('m1', 'mx1', ..., 'Izz<n>')``."""
        return param_names(self.n_joints)

    def joint_index(self, name: str) -> int:
        """Index of the joint called ``name``; :class:`UnknownJointError` if there is none."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise UnknownJointError(
                f"robot {self.name!r} has no joint {name!r}; "
                f"its joints are {list(self.joint_names)}"
            ) from None

    def joint_order(self, names: Sequence[str]) -> NDArray[np.intp]:
        """Column permutation that puts data with joint ``names`` into the robot's order.

        ``data[:, robot.joint_order(names)]`` has the robot's joints in the robot's order.

        Raises
        ------
        UnknownJointError
            If a name is not a joint of the robot, or a robot joint is missing from ``names``.
        """
        names = list(names)
        unknown = [n for n in names if n not in self.joint_names]
        if unknown:
            raise UnknownJointError(
                f"unknown joints {unknown} for robot {self.name!r}; its joints are "
                f"{list(self.joint_names)}"
            )
        missing = [n for n in self.joint_names if n not in names]
        if missing:
            raise UnknownJointError(
                f"joints {missing} of robot {self.name!r} are missing; the data have {names}"
            )
        return np.array([names.index(n) for n in self.joint_names], dtype=np.intp)

    def param_index(self, name: str) -> int:
        """Column of the standard parameter ``name`` (e.g. ``"mx2"``)."""
        return param_index(name, self.n_joints)

    # -- arrays for the kernels --------------------------------------------------------------
    @cached_property
    def parents(self) -> NDArray[np.intp]:
        """Parent index of every joint, shape (n,), -1 for the root."""
        return np.array([j.parent for j in self.joints], dtype=np.intp)

    @cached_property
    def is_prismatic(self) -> NDArray[np.bool_]:
        return np.array([j.kind == "prismatic" for j in self.joints])

    @cached_property
    def placements(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Stacked ``(rotations (n,3,3), translations (n,3), axes (n,3))`` of the joints."""
        return (
            np.ascontiguousarray([j.rotation for j in self.joints]),
            np.ascontiguousarray([j.translation for j in self.joints]),
            np.ascontiguousarray([j.axis for j in self.joints]),
        )

    @cached_property
    def ancestors(self) -> NDArray[np.bool_]:
        """``ancestors[j, i]`` is True when joint j moves link i (j is i or an ancestor)."""
        out = np.zeros((self.n_joints, self.n_joints), dtype=bool)
        for i in range(self.n_joints):
            k = i
            while k >= 0:
                out[k, i] = True
                k = self.joints[k].parent
        return out

    @cached_property
    def position_limits(self) -> NDArray[np.float64]:
        """``[[lower, upper], ...]`` per joint, shape (n, 2)."""
        return np.array([[j.lower, j.upper] for j in self.joints])

    @cached_property
    def velocity_limits(self) -> NDArray[np.float64]:
        return np.array([j.velocity for j in self.joints])

    def known_vector(self, known: Mapping[str, float] | None = None) -> dict[int, float]:
        """Known standard parameters as ``{column: value}`` (default: ``self.known``)."""
        known = self.known if known is None else known
        return {self.param_index(k): float(v) for k, v in known.items()}

    def fixed_frame(self, name: str) -> LinkFrame:
        """The link frame ``name``, which must be fixed to the root (the base side of joint 1).

        Raises
        ------
        RobotError
            If the robot has no such frame, or the link moves with a joint (its pose is not
            constant in the root frame).
        """
        frame = self.frames.get(name)
        fixed = [n for n, f in self.frames.items() if f.joint < 0]
        if frame is None:
            raise RobotError(
                f"robot {self.name!r} has no link frame {name!r}; the links fixed to its root "
                f"are {fixed}" + ("" if self.frames else " (only URDF robots list their links)")
            )
        if frame.joint >= 0:
            raise RobotError(
                f"link {name!r} of robot {self.name!r} moves with joint "
                f"{self.joints[frame.joint].name!r}: a base sensor frame must be fixed to the "
                f"root; the links fixed to the root are {fixed}"
            )
        return frame

    def replace(self, **changes) -> Robot:
        """A copy with some fields changed (e.g. ``robot.replace(sensor=...)``)."""
        return dataclasses.replace(self, **changes)

    def __repr__(self) -> str:
        kinds = "".join("P" if j.kind == "prismatic" else "R" for j in self.joints)
        axes = ",".join(self.sensor.axes)
        return f"Robot({self.name!r}, {self.n_joints} joints {kinds}, axes={axes})"


# -- built-in robots -------------------------------------------------------------------------


def planar(
    n: int,
    lengths: float | Sequence[float] = 1.0,
    masses: float | Sequence[float] = 1.0,
    first_moments: float | Sequence[float] = 0.5,
    inertias: float | Sequence[float] = 0.333,
    *,
    gravity: ArrayLike = (0.0, 0.0, -9.81),
    axes: Sequence[str] = ("fx", "fy", "tz"),
    name: str | None = None,
) -> Robot:
    """A planar arm of ``n`` revolute joints about vertical axes, moving in the horizontal plane.

    Link ``i`` lies along its frame's x axis; joint ``i+1`` sits at ``(l_i, 0, 0)``. Links are
    symmetric about their length, so ``my_i = 0`` is known. Gravity is normal to the plane and
    so does not act on the measured axes Fx, Fy, Tz.

    Parameters
    ----------
    n : int
        Number of joints.
    lengths : float or sequence of float
        Link lengths l_i, m.
    masses : float or sequence of float
        Link masses m_i, kg.
    first_moments : float or sequence of float
        First moments along the link c_xi = m_i x_ci, kg·m.
    inertias : float or sequence of float
        Inertias about the joint (vertical) axis I_i, kg·m².
    gravity : array_like, shape (3,)
        Gravity in the root frame, m/s².
    axes : sequence of str
        Measured axes of the base sensor.
    name : str, optional
    """
    if n < 1:
        raise InputError(f"a planar arm needs n >= 1 joints, got {n}")
    ls = per_entry(lengths, n, "lengths").tolist()
    ms = per_entry(masses, n, "masses").tolist()
    cs = per_entry(first_moments, n, "first_moments").tolist()
    izz = per_entry(inertias, n, "inertias").tolist()
    joints = []
    nominal = []
    for i in range(n):
        joints.append(
            Joint(
                name=f"joint{i + 1}",
                kind="revolute",
                parent=i - 1,
                translation=(ls[i - 1], 0.0, 0.0) if i > 0 else (0.0, 0.0, 0.0),
            )
        )
        # A slender symmetric link: Iyy = Izz, a small Ixx, no products of inertia.
        nominal.append([ms[i], cs[i], 0.0, 0.0, 0.01 * izz[i], 0.0, izz[i], 0.0, 0.0, izz[i]])
    return Robot(
        name=name or f"planar{n}",
        joints=tuple(joints),
        gravity=gravity,
        sensor=Sensor(axes=tuple(axes)),
        nominal=np.concatenate(nominal),
        known={f"my{i + 1}": 0.0 for i in range(n)},
        link_names=tuple(f"link{i + 1}" for i in range(n)),
    )


def planar3() -> Robot:
    """The paper's arm: 3 identical links, ``l = 1 m, m = 1 kg, I = 0.333 kg·m², c_x = 0.5 kg·m``.

    Measured axes Fx, Fy, Tz; ``my_i = 0`` known. Its wrench base parameters are
    ``[I3, cx3, I2 + m3 l2², cx2 + m3 l2, I1 + (m2+m3) l1², cx1 + (m2+m3) l1]``
    ``= [0.333, 0.5, 1.333, 1.5, 2.333, 2.5]`` (the paper's Eq. 21).
    """
    return planar(3, name="planar3")


def nominal_or_raise(robot: Robot) -> NDArray[np.float64]:
    """The robot's nominal parameters, or a :class:`ParameterError` saying there are none."""
    if robot.nominal is None:
        raise ParameterError(f"robot {robot.name!r} has no nominal parameters")
    return robot.nominal
