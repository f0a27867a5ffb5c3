"""``/robots``: built-in robots, bundled URDFs, and uploaded URDFs with their sensor."""

from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, File, Form, Path, Response, UploadFile, status
from pydantic import ValidationError
from sqlalchemy import select

from ident.errors import RobotError
from ident.limits import ReadLimits
from ident.params import inertial_problems
from ident.robot import BUILTIN_ROBOTS, Robot, sensor_words
from ident.robot.inertials import urdf_inertial_problems
from ident.robot.isolated import from_urdf_isolated
from ident.robot.urdf_check import read_urdf_bytes
from ident_service.deps import ApiKeyDep, SettingsDep, StorageDep
from ident_service.errors import BadRequest, PayloadTooLarge, validation_message
from ident_service.location import located
from ident_service.logs_store import safe_display_name, scrub
from ident_service.mapping import mount_words, mounted
from ident_service.robots import builtin_ids, get_robot, sensor_to_dict
from ident_service.schemas import ROBOT_ID_PATTERN, Error, RobotOut, SensorSpec
from ident_service.storage import RobotRow, UploadTooLarge
from ident_service.storage.db import new_id

router = APIRouter(prefix="/robots", tags=["robots"], dependencies=[ApiKeyDep])
ERRORS = {404: {"model": Error}, 413: {"model": Error}, 422: {"model": Error}}


def robot_out(robot: Robot, robot_id: str, source: str, created_at=None) -> RobotOut:
    return RobotOut(
        id=robot_id,
        name=robot.name,
        source=source,
        n_joints=robot.n_joints,
        joint_names=list(robot.joint_names),
        joint_kinds=[j.kind for j in robot.joints],
        gravity=[float(g) for g in robot.gravity],
        sensor=sensor_words(robot.sensor),
        known=dict(robot.known),
        has_nominal=robot.nominal is not None,
        created_at=created_at,
    )


@router.get("", response_model=list[RobotOut], summary="Every robot: built-in, bundled, uploaded")
def list_robots(storage: StorageDep) -> list[RobotOut]:
    out = []
    for robot_id in builtin_ids():
        source = "builtin" if robot_id in BUILTIN_ROBOTS else "bundled"
        out.append(robot_out(get_robot(storage, robot_id), robot_id, source))
    with storage.session() as s:
        rows = list(s.scalars(select(RobotRow).order_by(RobotRow.created_at)))
    for row in rows:
        out.append(robot_out(get_robot(storage, row.id), row.id, "uploaded", row.created_at))
    return out


@router.get("/{robot_id}", response_model=RobotOut, responses=ERRORS, summary="One robot")
def read_robot(
    storage: StorageDep, robot_id: Annotated[str, Path(pattern=ROBOT_ID_PATTERN)]
) -> RobotOut:
    robot = get_robot(storage, robot_id)
    if robot_id in BUILTIN_ROBOTS:
        return robot_out(robot, robot_id, "builtin")
    with storage.session() as s:
        row = s.get(RobotRow, robot_id)
    if row is None:
        return robot_out(robot, robot_id, "bundled")
    return robot_out(robot, robot_id, "uploaded", row.created_at)


def _parse_json_field(text: str | None, what: str):
    if text is None or text.strip() == "":
        return None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadRequest(f"{what} must be JSON: {exc}") from None


OLD_SENSOR_KEYS = ("rotation", "translation")


def sensor_description(words: object) -> SensorSpec:
    """The sensor of an upload in the one sensor schema (:class:`SensorSpec`); 422 otherwise,
    naming xyz/rpy for the keys of the former schema (rotation, translation)."""
    if not isinstance(words, dict):
        raise BadRequest(f"invalid sensor description: expected a JSON object, got {words!r}")
    old = [key for key in OLD_SENSOR_KEYS if key in words]
    if old:
        raise BadRequest(
            f"invalid sensor description: {', '.join(old)} are not sensor keys; give the pose "
            "as xyz (m) and rpy (URDF roll-pitch-yaw, rad), or frame (a URDF link fixed to the "
            "root), as the file of `ident identify --sensor FILE`"
        )
    try:
        return SensorSpec.model_validate(words)
    except ValidationError as exc:
        raise BadRequest(
            f"invalid sensor description: {validation_message(exc.errors(include_url=False))}"
        ) from None


def check_inertials(robot: Robot) -> None:
    """Refuse non-physical inertials (negative or NaN mass, impossible inertia): 422."""
    if robot.nominal is None:
        return
    problems = inertial_problems(robot.nominal, robot.link_names)
    if problems:
        raise RobotError(not_physical(problems))


def not_physical(problems: list[str]) -> str:
    more = f" (and {len(problems) - 3} more links)" if len(problems) > 3 else ""
    return "the URDF's inertials are not physical: " + "; ".join(problems[:3]) + more


@router.post(
    "",
    response_model=RobotOut,
    status_code=status.HTTP_201_CREATED,
    responses=ERRORS,
    summary="Upload a URDF and its sensor description",
)
def create_robot(
    storage: StorageDep,
    settings: SettingsDep,
    response: Response,
    file: Annotated[UploadFile, File(description="The URDF (XML).")],
    sensor: Annotated[
        str | None,
        Form(
            description="The sensor as JSON in the one sensor schema, as the file of `ident "
            'identify --sensor FILE`: {"xyz": [0, 0, -0.05], "rpy": [0, 0, 3.14159], "frame": '
            '"link", "sign": -1, "axes": ["fx", "fy", "tz"]}, every key optional (default: at '
            "the URDF's root, all six axes, sign +1); answered in the same schema."
        ),
    ] = None,
    name: Annotated[str | None, Form(max_length=200, description="Display name.")] = None,
    gravity: Annotated[
        str | None, Form(description="Gravity in the root frame as JSON [gx, gy, gz], m/s².")
    ] = None,
) -> RobotOut:
    sensor_spec = sensor_description(_parse_json_field(sensor, "sensor") or {})
    grav = _parse_json_field(gravity, "gravity")
    if grav is None:
        grav = [0.0, 0.0, -9.81]
    if (
        not isinstance(grav, list)
        or len(grav) != 3
        or not all(isinstance(g, int | float) and not isinstance(g, bool) for g in grav)
        or not all(abs(g) < 1e6 for g in grav)
    ):
        raise BadRequest(f"gravity must be a JSON list of 3 finite numbers, got {gravity!r}")
    try:
        staged = storage.blobs.stage(file.file, limit=settings.max_upload_bytes)
    except UploadTooLarge as exc:
        raise PayloadTooLarge(str(exc)) from None
    try:
        if b"<robot" not in staged.head:
            raise RobotError("the file is not a URDF: no <robot> element in its first 4 KiB")
        display = safe_display_name(file.filename, "urdf")
        limits = ReadLimits.from_settings(settings.limits)
        data = read_urdf_bytes(staged.path, limits, repr(display))  # max_urdf_bytes first
        problems = urdf_inertial_problems(data)  # before the parser
        if problems:
            raise RobotError(not_physical(problems))
        # the limits (joints, nesting) checked here, Pinocchio's parse in a worker process:
        # a file that crashes the parser cannot take the server down
        robot = from_urdf_isolated(
            staged.path, gravity=grav, name=name or None, limits=limits, label=display
        )
        # the sensor as `--sensor FILE` mounts it (a frame: a link fixed to the root)
        robot = mounted(robot, mount_words({"sensor": sensor_spec.model_dump()}))
        sensor_obj = robot.sensor
        check_inertials(robot)
    except RobotError as exc:  # the user knows the file by its name, not the staged path
        storage.blobs.discard(staged)
        display = safe_display_name(file.filename, "urdf")
        raise RobotError(scrub(str(exc), staged.path, display)) from None
    except Exception:
        storage.blobs.discard(staged)
        raise
    storage.blobs.commit(staged, ".urdf")
    row = RobotRow(
        id=new_id("rob"),
        name=robot.name[:200],
        urdf_sha256=staged.sha256,
        sensor=sensor_to_dict(sensor_obj),
        gravity=[float(g) for g in grav],
        joint_names=list(robot.joint_names),
    )
    with storage.session() as s:
        s.add(row)
    return located(response, robot_out(robot, row.id, "uploaded", row.created_at), "/robots")
