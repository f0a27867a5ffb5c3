"""URDF robots through Pinocchio's parser, and Pinocchio models of any :class:`Robot`.

:func:`parse_urdf` reads a file into plain data (:class:`~ident.robot.parsed.ParsedUrdf`),
:func:`from_urdf` makes the :class:`Robot` of it.

Pinocchio merges links attached by fixed joints into their parent body (inertias summed about
the parent joint frame); continuous joints become revolute joints with one coordinate here.

Before Pinocchio sees a file, :func:`ident.robot.urdf_check.check_urdf` checks its size, XML
nesting, joint count and inertial values against :class:`~ident.limits.ReadLimits` (Pinocchio's
parser overflows its stack on a chain of about 4000 joints); Pinocchio then parses the very
bytes that were checked (:func:`parse_urdf_bytes`). :func:`ident.robot.isolated.from_urdf_isolated`
runs that parse in a separate process, for servers.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pinocchio as pin

from ident.errors import InputError, RobotError
from ident.limits import ReadLimits
from ident.robot.description import Robot, Sensor
from ident.robot.parsed import ParsedFrame, ParsedJoint, ParsedUrdf, robot_from_parsed
from ident.robot.urdf_check import check_urdf, read_urdf_bytes

_AXIS_OF = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_kind_and_axis(jmodel) -> tuple[str, np.ndarray]:
    short = jmodel.shortname()
    for prefix, kind in (
        ("JointModelRUB", "revolute"),
        ("JointModelR", "revolute"),
        ("JointModelP", "prismatic"),
    ):
        tail = short[len(prefix) :]
        if short.startswith(prefix) and tail in _AXIS_OF:
            return kind, np.array(_AXIS_OF[tail])
    if short in ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned"):
        return "revolute", np.array(jmodel.extract().axis, dtype=float)
    if short == "JointModelPrismaticUnaligned":
        return "prismatic", np.array(jmodel.extract().axis, dtype=float)
    raise RobotError(
        f"joint type {short} is not supported: only revolute, continuous and prismatic joints"
    )


def from_urdf(
    path: str | os.PathLike,
    *,
    sensor: Sensor | None = None,
    gravity=(0.0, 0.0, -9.81),
    name: str | None = None,
    limits: ReadLimits | None = None,
    strict_inertials: bool = False,
) -> Robot:
    """Read a fixed-base robot from a URDF file.

    Parameters
    ----------
    path : path-like
        The URDF file.
    sensor : Sensor, optional
        The base sensor (default: at the root link origin, all six axes).
    gravity : array_like, shape (3,)
        Gravity in the root frame, m/s².
    name : str, optional
        Robot name (default: the URDF's robot name).
    limits : ReadLimits, optional
        ``max_urdf_bytes``, ``max_joints``, ``max_xml_depth``, checked before Pinocchio parses
        the file (default :data:`~ident.limits.DEFAULT_LIMITS`).
    strict_inertials : bool
        Refuse non-physical inertials (:func:`ident.robot.inertials.urdf_inertial_problems`);
        non-finite values and negative masses are always refused.

    Raises
    ------
    RobotError
        If the file does not exist, exceeds a limit, does not parse, has non-physical
        inertial values, or uses unsupported joints.
    """
    parsed = parse_urdf(path, limits=limits, strict_inertials=strict_inertials)
    return robot_from_parsed(parsed, sensor=sensor, gravity=gravity, name=name)


def parse_urdf(
    path: str | os.PathLike,
    *,
    limits: ReadLimits | None = None,
    strict_inertials: bool = False,
) -> ParsedUrdf:
    """The robot of a URDF file as plain data (:mod:`ident.robot.parsed`), through Pinocchio,
    after :func:`~ident.robot.urdf_check.check_urdf` (see :func:`from_urdf`).

    Raises
    ------
    RobotError
        If the file does not exist, exceeds a limit, does not parse, or uses unsupported
        joints.
    """
    path = Path(path)
    data = read_urdf_bytes(path, limits)
    check_urdf(data, repr(path.name), limits, strict_inertials=strict_inertials)
    return parse_urdf_bytes(data, path.stem)


def parse_urdf_bytes(data: bytes, stem: str) -> ParsedUrdf:
    """:func:`parse_urdf` of URDF bytes already checked by
    :func:`~ident.robot.urdf_check.check_urdf` (``stem`` names them in messages and is the
    default robot name)."""
    where = repr(f"{stem}.urdf")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise RobotError(f"URDF file {where} is not UTF-8 text") from None
    with _parser_stderr() as printed:
        try:
            model = pin.buildModelFromXML(text)
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with parser text
            failure = exc
        else:
            failure = None
    if failure is not None:  # urdfdom's own lines (it prints them to fd 2) say what is wrong
        said = "; ".join(printed.lines)
        because = f"{said} ({failure})" if said else str(failure)
        raise RobotError(f"URDF file {where} does not parse: {because[:500]}") from None
    printed.replay()  # a parse that succeeded: its warnings on stderr as before
    if model.njoints < 2:
        raise RobotError(f"URDF file {where} has no moving joints")
    joints: list[ParsedJoint] = []
    nominal: list[float] = []
    for jid in range(1, model.njoints):
        jmodel = model.joints[jid]
        if jmodel.nq != 1 and not jmodel.shortname().startswith(
            ("JointModelRUB", "JointModelRevoluteUnbounded")
        ):
            raise RobotError(
                f"joint {model.names[jid]!r} of {where} has {jmodel.nv} degrees of freedom; "
                "only 1-DOF revolute, continuous and prismatic joints are supported"
            )
        kind, axis = _joint_kind_and_axis(jmodel)
        placement = model.jointPlacements[jid]
        iv = jmodel.idx_v
        iq = jmodel.idx_q
        bounded = jmodel.nq == 1
        joints.append(
            ParsedJoint(
                name=model.names[jid],
                kind=kind,
                parent=int(model.parents[jid]) - 1,
                rotation=np.array(placement.rotation, dtype=float).tolist(),
                translation=np.array(placement.translation, dtype=float).tolist(),
                axis=np.asarray(axis, dtype=float).tolist(),
                lower=float(model.lowerPositionLimit[iq]) if bounded else -np.inf,
                upper=float(model.upperPositionLimit[iq]) if bounded else np.inf,
                velocity=float(model.velocityLimit[iv]),
                effort=float(model.effortLimit[iv]),
            )
        )
        nominal += np.array(model.inertias[jid].toDynamicParameters(), dtype=float).tolist()
    link_names = []
    for jid in range(1, model.njoints):
        bodies = [
            f.name for f in model.frames if f.parentJoint == jid and f.type == pin.FrameType.BODY
        ]
        link_names.append(bodies[0] if bodies else model.names[jid])
    return ParsedUrdf(
        name=model.name or stem,
        joints=joints,
        nominal=nominal,
        link_names=link_names,
        frames=_link_frames(model),
    )


class _Printed:
    """What the URDF parser printed on fd 2 during a parse."""

    def __init__(self) -> None:
        self.raw = b""

    @property
    def lines(self) -> list[str]:
        """urdfdom's messages, without its ``Error:`` prefixes and its source locations
        (``at line 607 in /project/urdfdom/...``: the build machine's paths)."""
        out = []
        for line in self.raw.decode("utf-8", "replace").splitlines():
            line = line.strip()
            if not line or (line.startswith("at line ") and " in " in line):
                continue
            for prefix in ("Error:", "Warning:"):
                line = line.removeprefix(prefix).strip()
            out.append(line)
        return out

    def replay(self) -> None:
        """Write what was printed to stderr after all."""
        if self.raw:
            import sys

            sys.stderr.write(self.raw.decode("utf-8", "replace"))


@contextmanager
def _parser_stderr() -> Iterator[_Printed]:
    """File descriptor 2 captured into a temporary file for the block: Pinocchio's URDF parser
    (urdfdom, C++) prints why a file does not parse there, not into the exception; the CLI
    makes it part of the one ``error:`` line. Without a usable fd 2, nothing is captured."""
    import sys
    import tempfile

    printed = _Printed()
    try:
        saved = os.dup(2)
    except OSError:
        yield printed
        return
    with tempfile.TemporaryFile() as sink:
        sys.stderr.flush()
        os.dup2(sink.fileno(), 2)
        try:
            yield printed
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            printed.raw = sink.read(64 * 1024)


def _link_frames(model) -> dict[str, ParsedFrame]:
    """Every link (BODY frame) of the model: its pose in the root frame at ``q = 0`` and the
    joint that moves it (-1: fixed to the root)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    out = {}
    for fid, frame in enumerate(model.frames):
        if frame.type != pin.FrameType.BODY:
            continue
        pose = data.oMf[fid]
        out[frame.name] = ParsedFrame(
            rotation=np.array(pose.rotation, dtype=float).tolist(),
            translation=np.array(pose.translation, dtype=float).tolist(),
            joint=int(frame.parentJoint) - 1,
        )
    return out


def _inertia(pi_link: np.ndarray, name: str) -> pin.Inertia:
    """Pinocchio inertia of one link's 10 parameters (massless links allowed if h = 0)."""
    if pi_link[0] != 0:
        return pin.Inertia.FromDynamicParameters(np.asarray(pi_link, dtype=float))
    if np.any(pi_link[1:4] != 0):
        raise RobotError(f"link of joint {name!r} has no mass but a non-zero first moment")
    rotational = np.array(
        [
            [pi_link[4], pi_link[5], pi_link[7]],
            [pi_link[5], pi_link[6], pi_link[8]],
            [pi_link[7], pi_link[8], pi_link[9]],
        ]
    )
    return pin.Inertia(0.0, np.zeros(3), rotational)


def to_pinocchio(
    robot: Robot, pi: np.ndarray | None = None, *, free_flyer: bool = False
) -> pin.Model:
    """A Pinocchio model of ``robot`` with standard parameters ``pi`` (default: nominal).

    Parameters
    ----------
    robot : Robot
    pi : ndarray, shape (robot.n_params,), optional
    free_flyer : bool
        Put a free-flyer joint (with a massless root body) between the world and the root
        frame, so that the first 6 rows of inverse dynamics are the wrench on the root body.

    Returns
    -------
    pinocchio.Model
        With ``model.gravity`` set to ``robot.gravity``. Joint ``i`` of the robot is Pinocchio
        joint ``i + 1`` (``i + 2`` with a free flyer).
    """
    if pi is None:
        pi = robot.nominal if robot.nominal is not None else np.zeros(robot.n_params)
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (robot.n_params,):
        raise InputError(f"pi must have shape ({robot.n_params},), got {pi.shape!r}")
    if not np.all(np.isfinite(pi)):
        raise InputError("pi must be finite")
    pi = pi.reshape(robot.n_joints, 10)
    model = pin.Model()
    model.name = robot.name
    offset = 0
    if free_flyer:
        root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
        model.appendBodyToJoint(root, pin.Inertia.Zero(), pin.SE3.Identity())
        offset = root
    for i, joint in enumerate(robot.joints):
        if joint.kind == "revolute":
            jmodel = pin.JointModelRevoluteUnaligned(np.array(joint.axis))
        else:
            jmodel = pin.JointModelPrismaticUnaligned(np.array(joint.axis))
        parent = offset if joint.parent < 0 else joint.parent + 1 + offset
        placement = pin.SE3(np.array(joint.rotation), np.array(joint.translation))
        jid = model.addJoint(parent, jmodel, placement, joint.name)
        model.appendBodyToJoint(jid, _inertia(pi[i], joint.name), pin.SE3.Identity())
    model.gravity = pin.Motion(np.concatenate([robot.gravity, np.zeros(3)]))
    return model
