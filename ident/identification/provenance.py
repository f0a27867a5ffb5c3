"""What an estimate records of how it was made, and using it again: :func:`provenance_record`,
:func:`robot_for_estimate`, :func:`check_robot`.

An estimate belongs to a robot (its kinematics and parameter layout: the
:func:`~ident.robot.parsed.layout_fingerprint`), a sensor (pose, sign, measured axes), a gravity
vector, a way of reading the logs (the mapping: columns, topics, time source) and a way of
making rows (filter, trim, friction and armature, resampling). The identification writes them
into :attr:`Estimate.provenance <ident.estimation.estimate.Estimate.provenance>`; ``ident
predict``, ``ident feedforward``, ``ident export-urdf`` and ``POST /estimates/{id}/predict``
take them from there, so that nothing has to be repeated (a forgotten ``--gravity`` used to
give other numbers silently). What the user gives again on top is an *override*, reported as
one line each (:attr:`Applied.overrides`); a robot of another fingerprint is an error that
names both.

Estimates written before the record existed have an empty one: they are used with the robot,
sensor and gravity given, as before.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np

from ident.errors import InputError
from ident.estimation.estimate import Estimate
from ident.identification.rowspec import RowSpec
from ident.robot import Robot, RobotMount
from ident.robot.parsed import layout_fingerprint

RECORD_FORMAT = 1
"""Version of the record's layout (``provenance["format"]``)."""


def rpy_of(rotation: Any) -> list[float]:
    """URDF roll-pitch-yaw (rad) of a rotation matrix: the inverse of
    :func:`~ident.robot.mount.rpy_matrix` (pitch in [-pi/2, pi/2])."""
    r = np.asarray(rotation, dtype=float)
    pitch = float(np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0])))
    if np.hypot(r[0, 0], r[1, 0]) < 1e-12:  # gimbal lock: yaw folded into roll
        return [float(np.arctan2(-r[1, 2], r[1, 1])) + 0.0, pitch + 0.0, 0.0]
    angles = [float(np.arctan2(r[2, 1], r[2, 2])), pitch, float(np.arctan2(r[1, 0], r[0, 0]))]
    return [a + 0.0 for a in angles]  # no -0.0


def sensor_record(robot: Robot) -> dict[str, Any]:
    """The sensor of ``robot`` as recorded: ``xyz``, ``rpy`` (readable), ``rotation`` (exact),
    ``sign`` and ``axes``."""
    s = robot.sensor
    return {
        "xyz": [float(v) for v in s.translation],
        "rpy": rpy_of(s.rotation),
        "rotation": [[float(v) for v in row] for row in s.rotation],
        "sign": int(s.sign),
        "axes": list(s.axes),
    }


def rows_record(spec: RowSpec, dt: float | None) -> dict[str, Any]:
    """The :meth:`RowSpec.parse` words of ``spec`` (``RowSpec.parse(**words)`` gives it back),
    every one written out (a later default does not change what an old estimate means), with
    the trim used at the logs' step ``dt`` (``trim_s``)."""
    side = spec.joint_side
    words: dict[str, Any] = {
        "form": spec.form,
        "filter": spec.filter,
        "model": spec.model,
        "bias": bool(spec.bias),
        "trim": spec.trim,
        "friction": side.text() or "none",  # "none" written out: not the model's default
        "armature": bool(spec.armature),
        "resample": spec.resample,
        "max_gap": spec.max_gap,
        "static_threshold": float(spec.static_threshold),
    }
    if dt:
        words["trim_s"] = spec.trim_samples(dt) * float(dt)
    return words


def row_spec_of(words: Mapping[str, Any]) -> RowSpec:
    """The :class:`RowSpec` of recorded row words (:func:`rows_record`)."""
    keys = ("filter", "form", "model", "bias", "trim", "friction", "armature", "resample",
            "max_gap", "static_threshold")  # fmt: skip
    return RowSpec.parse(**{k: words[k] for k in keys if k in words})


def provenance_record(
    robot: Robot,
    spec: RowSpec,
    *,
    robot_spec: str | None = None,
    dt: float | None = None,
    log_gravity: Sequence[Any] | None = None,
) -> dict[str, Any]:
    """The record of an identification of ``robot`` (mounted: its sensor and gravity are the
    run's) with rows ``spec`` on logs of step ``dt``."""
    out: dict[str, Any] = {
        "format": RECORD_FORMAT,
        "robot": {
            "spec": robot_spec or robot.name,
            "name": robot.name,
            "fingerprint": layout_fingerprint(robot),
        },
        "sensor": sensor_record(robot),
        "gravity": [float(g) for g in robot.gravity],
        "rows": rows_record(spec, dt),
    }
    if log_gravity:
        out["log_gravity"] = [[float(x) for x in g] for g in log_gravity]
    return out


def record_inputs(
    estimate: Estimate,
    *,
    mapping: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None = None,
    mount: Mapping[str, Any] | None = None,
) -> Estimate:
    """``estimate`` with the words the logs were read with (``mapping``:
    :attr:`LogMapping.words <ident.ingest.mapping.LogMapping.words>`, one for all the logs or
    one per log) and the mount words as given (:attr:`RobotMount.words
    <ident.robot.mount.RobotMount.words>`, e.g. ``{"sensor": {"frame": "ft"}}``) recorded."""
    record = dict(estimate.provenance)
    if mapping is not None:
        if not isinstance(mapping, Mapping):
            words = [dict(m) for m in mapping]
            mapping = words[0] if words and all(w == words[0] for w in words) else words
        record["mapping"] = dict(mapping) if isinstance(mapping, Mapping) else mapping
    if mount is not None:
        record["mount"] = dict(mount)
    return replace(estimate, provenance=record)


def _short(fingerprint: str) -> str:
    return fingerprint[:12]


def check_robot(
    estimate: Estimate | Mapping[str, Any], robot: Robot, *, given: str | None = None
) -> None:
    """Raise :class:`InputError` when ``robot`` has another layout fingerprint than the robot
    the estimate (an :class:`Estimate` or its JSON dict) was identified on (nothing to check in
    an estimate without a record).

    ``given`` is how the user named ``robot`` (``--robot panda``), for the message.
    """
    if isinstance(estimate, Mapping):
        record = estimate.get("provenance") or {}
    else:
        record = estimate.provenance
    was = record.get("robot") or {}
    recorded = was.get("fingerprint")
    if not recorded:
        return
    actual = layout_fingerprint(robot)
    if actual == recorded:
        return
    named = repr(robot.name)
    if given and given != robot.name:
        named = f"{given!r} (robot {robot.name!r})"
    joints = (
        len(estimate.get("joint_names") or ())
        if isinstance(estimate, Mapping)
        else len(estimate.joint_names)
    )
    raise InputError(
        f"wrong robot: the estimate was identified on robot {was.get('name')!r} (given as "
        f"{was.get('spec')!r}; {joints} joints, fingerprint {_short(recorded)}), not on {named} "
        f"({robot.n_joints} joints, fingerprint {_short(actual)}): their kinematics or parameter "
        "layout differ"
    )


class Applied(NamedTuple):
    """A robot made ready for an estimate, and what the user's words changed.

    Attributes
    ----------
    robot : Robot
        With the estimate's sensor and gravity, and the user's mount on top.
    overrides : list of str
        One line per recorded choice the user's words replaced (``"gravity [0, -9.81, 0]
        m/s² (the estimate's: [0, 0, -9.81])"``); empty when nothing was overridden.
    """

    robot: Robot
    overrides: list[str]


def _numbers(values: Any) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in np.ravel(values)) + "]"


def recorded_robot(robot: Robot, estimate: Estimate) -> Robot:
    """``robot`` with the estimate's recorded sensor and gravity (itself without a record)."""
    record = estimate.provenance
    changes: dict[str, Any] = {}
    sensor = record.get("sensor")
    if sensor:
        changes["sensor"] = robot.sensor.replace(
            rotation=np.array(sensor["rotation"], dtype=float),
            translation=np.array(sensor["xyz"], dtype=float),
            sign=int(sensor["sign"]),
            axes=tuple(sensor["axes"]),
        )
    if record.get("gravity") is not None:
        changes["gravity"] = np.array(record["gravity"], dtype=float)
    return robot.replace(**changes) if changes else robot


def _differences(before: Robot, after: Robot) -> list[str]:
    """The mount fields that differ between ``before`` (the estimate's) and ``after``."""
    lines = []
    if not np.array_equal(before.gravity, after.gravity):
        lines.append(
            f"gravity {_numbers(after.gravity)} m/s² (the estimate's: {_numbers(before.gravity)})"
        )
    a, b = before.sensor, after.sensor
    if not np.array_equal(a.translation, b.translation):
        lines.append(
            f"sensor xyz {_numbers(b.translation)} m (the estimate's: {_numbers(a.translation)})"
        )
    if not np.array_equal(a.rotation, b.rotation):
        lines.append(
            f"sensor rpy {_numbers(rpy_of(b.rotation))} rad (the estimate's: "
            f"{_numbers(rpy_of(a.rotation))})"
        )
    if a.sign != b.sign:
        lines.append(f"sensor sign {b.sign:+d} (the estimate's: {a.sign:+d})")
    if a.axes != b.axes:
        lines.append(f"sensor axes {list(b.axes)} (the estimate's: {list(a.axes)})")
    return lines


def recorded_spec(estimate: Estimate) -> str | None:
    """How the robot was given to the identification (``planar3``, a URDF path), if recorded."""
    return (estimate.provenance.get("robot") or {}).get("spec") or None


def robot_for_estimate(
    estimate: Estimate,
    robot: str | None,
    mount: RobotMount | None = None,
    *,
    load: Callable[[str], Robot] | None = None,
) -> Applied:
    """The robot an estimate is used on: ``robot`` (how the user named it) or the recorded one,
    checked against the recorded fingerprint, with the recorded sensor and gravity and
    ``mount`` (the user's ``--sensor``, ``--sensor-frame``, ``--gravity``) on top.

    Parameters
    ----------
    estimate : Estimate
    robot : str or None
        ``--robot``: None takes the recorded spec.
    mount : RobotMount, optional
    load : callable, optional
        ``spec -> Robot`` (default :func:`ident.robot.load_robot`).

    Raises
    ------
    InputError
        Without ``robot`` when the estimate records none, or its robot cannot be loaded; when
        the robot has another fingerprint (:func:`check_robot`).
    """
    from ident.errors import RobotError

    if load is None:
        from ident.robot import load_robot as load
    recorded = recorded_spec(estimate)
    spec = robot if robot is not None else recorded
    if spec is None:
        raise InputError("the estimate does not record its robot: give it with --robot")
    try:
        base = load(spec)
    except RobotError as exc:
        if robot is not None:
            raise
        raise InputError(
            f"the estimate's robot {spec!r} cannot be loaded here ({exc}); give it with --robot"
        ) from None
    check_robot(estimate, base, given=robot)
    overrides = []
    if robot is not None and recorded is not None and robot != recorded:
        overrides.append(f"robot {robot!r} (the estimate's: {recorded!r}; same fingerprint)")
    with_record = recorded_robot(base, estimate)
    final = with_record if mount is None else mount.apply(with_record)
    if estimate.provenance:
        overrides += _differences(with_record, final)
    return Applied(final, overrides)


def mapping_for_log(
    estimate: Estimate, given: Mapping[str, Any], *, bag: bool
) -> tuple[dict[str, Any], list[str]]:
    """The mapping words to read a log with: the estimate's recorded mapping, those that apply
    to the log's kind (columns to CSV files, topics and the time source to bags), with the
    user's ``given`` words (None: not given) on top; and one override line per given word that
    replaces a recorded one."""
    recorded = estimate.provenance.get("mapping")
    if isinstance(recorded, list):  # one per log: the first log's
        recorded = recorded[0] if recorded else None
    recorded = dict(recorded or {})
    applies = ("joint_topic", "wrench_topic", "time_source") if bag else ("columns",)
    words = {k: v for k, v in recorded.items() if k in applies}
    overrides = []
    for key, value in given.items():
        if value is None:
            continue
        if key in words and words[key] != value:
            overrides.append(f"{key} {value!r} (the estimate's: {words[key]!r})")
        words[key] = value
    return words, overrides
