"""``/robots``: built-in robots, bundled URDFs, and uploaded URDFs with their sensor."""

from __future__ import annotations

import datetime as dt
import re
from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Path, Query, Response, UploadFile, status
from pydantic import ValidationError
from sqlalchemy import and_, func, or_, select
from sqlalchemy.exc import IntegrityError

from ident.errors import RobotError
from ident.limits import ReadLimits
from ident.params import inertial_problems
from ident.robot import Robot, sensor_words
from ident.robot.inertials import urdf_inertial_problems
from ident.robot.isolated import from_urdf_isolated
from ident.robot.urdf_check import read_urdf_bytes
from ident_service import jsonsafe
from ident_service.deps import ApiKeyDep, PrincipalDep, RunnerDep, SettingsDep, StorageDep
from ident_service.errors import BadRequest, Conflict, PayloadTooLarge, validation_message
from ident_service.lifecycle import CascadeQuery, delete_jobs_of
from ident_service.location import located
from ident_service.logs_store import safe_display_name, scrub
from ident_service.mapping import mount_words, mounted
from ident_service.ownership import Viewer, owner_name, same_owner, visible
from ident_service.paging import (
    CursorQuery,
    LimitQuery,
    OffsetQuery,
    check_paging,
    decode_cursor,
    encode_cursor,
)
from ident_service.robots import builtin_ids, get_robot, resolve_robot, sensor_to_dict, source_of
from ident_service.schemas import (
    ID_PATTERN,
    ROBOT_ID_PATTERN,
    Error,
    RobotList,
    RobotOut,
    SensorSpec,
)
from ident_service.settings import Limits
from ident_service.storage import RobotRow, UploadTooLarge
from ident_service.storage.db import new_id

router = APIRouter(prefix="/robots", tags=["robots"], dependencies=[ApiKeyDep])
ERRORS = {
    404: {"model": Error},
    409: {"model": Error},
    413: {"model": Error},
    422: {"model": Error},
}
Source = Literal["builtin", "bundled", "uploaded"]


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


def shipped_ids(source: str | None) -> list[str]:
    """The ids of the robots that ship with ident (built-ins, then bundled URDFs) of a source."""
    return [i for i in builtin_ids() if source in (None, source_of(i))]


def robot_key(item: RobotOut) -> list:
    """A robot's place in the list: shipped robots by their order, then uploads by age."""
    if item.source != "uploaded":
        return [0, builtin_ids().index(item.id), ""]
    return [1, item.created_at.isoformat(), item.id]


def shipped_page(storage, ids: list[str], key: list | None, limit: int) -> list[RobotOut]:
    """Up to ``limit`` shipped robots after ``key`` (none after an uploaded robot's key)."""
    if key is not None and key[0] != 0:
        return []
    start = 0 if key is None else int(key[1]) + 1
    order = builtin_ids()
    chosen = [i for i in ids if order.index(i) >= start][:limit]
    return [robot_out(get_robot(storage, i, None), i, source_of(i)) for i in chosen]


def uploaded_page(storage, viewer: Viewer, key: list | None, limit: int) -> list[RobotOut]:
    """Up to ``limit`` uploaded robots ``viewer`` sees, oldest first, after ``key``."""
    query = (
        select(RobotRow)
        .where(*visible(viewer, RobotRow.owner_key))
        .order_by(RobotRow.created_at, RobotRow.id)
        .limit(limit)
    )
    if key is not None and key[0] == 1:
        created = dt.datetime.fromisoformat(key[1])
        query = query.where(
            or_(
                RobotRow.created_at > created,
                and_(RobotRow.created_at == created, RobotRow.id > key[2]),
            )
        )
    with storage.session() as s:
        rows = list(s.scalars(query))
    return [
        robot_out(get_robot(storage, r.id, viewer), r.id, "uploaded", r.created_at) for r in rows
    ]


def robot_cursor_key(cursor: str | None) -> list | None:
    """The key in a ``GET /robots`` cursor; 422 if it is not one."""
    if cursor is None:
        return None
    key = decode_cursor("robots", cursor)
    valid = len(key) == 3 and (
        (key[0] == 0 and isinstance(key[1], int) and key[1] >= 0)
        or (key[0] == 1 and isinstance(key[1], str) and isinstance(key[2], str))
    )
    if valid and key[0] == 1:
        try:
            valid = dt.datetime.fromisoformat(key[1]).tzinfo is not None
        except ValueError:
            valid = False
    if not valid:
        raise BadRequest("cursor is not a next_cursor of GET /robots; start again without it")
    return key


@router.get(
    "",
    response_model=RobotList,
    summary="Robots: built-in, then bundled URDFs, then uploaded (oldest first), by pages",
)
def list_robots(
    storage: StorageDep,
    principal: PrincipalDep,
    source: Annotated[Source | None, Query(description="Only robots of this source.")] = None,
    limit: LimitQuery = 100,
    offset: OffsetQuery = 0,
    cursor: CursorQuery = None,
) -> RobotList:
    check_paging(cursor, offset)
    key = robot_cursor_key(cursor)
    ids = shipped_ids(source) if source != "uploaded" else []
    with storage.session() as s:
        uploads = (
            0
            if source not in (None, "uploaded")
            else s.scalar(
                select(func.count())
                .select_from(RobotRow)
                .where(*visible(principal, RobotRow.owner_key))
            )
            or 0
        )
    want = offset + limit + 1
    items = shipped_page(storage, ids, key, want)
    if len(items) < want and source in (None, "uploaded"):
        items += uploaded_page(storage, principal, key, want - len(items))
    items = items[offset:]
    more = len(items) > limit
    items = items[:limit]
    next_cursor = encode_cursor("robots", robot_key(items[-1])) if more else None
    return RobotList(items=items, total=len(ids) + uploads, next_cursor=next_cursor)


@router.get("/{robot_id}", response_model=RobotOut, responses=ERRORS, summary="One robot")
def read_robot(
    storage: StorageDep,
    principal: PrincipalDep,
    robot_id: Annotated[
        str, Path(pattern=ROBOT_ID_PATTERN, description="A robot id, or an uploaded robot's name.")
    ],
) -> RobotOut:
    robot_id, source, row = resolve_robot(storage, robot_id, principal)
    robot = get_robot(storage, robot_id, principal)
    return robot_out(robot, robot_id, source, row.created_at if row is not None else None)


@router.delete(
    "/{robot_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    response_class=Response,
    responses={204: {"description": "Deleted, with its URDF (unless another robot has it)."}}
    | ERRORS,
    summary="Delete an uploaded robot (409 while estimates use it, unless cascade=true)",
)
def delete_robot(
    storage: StorageDep,
    runner: RunnerDep,
    principal: PrincipalDep,
    robot_id: Annotated[
        str, Path(pattern=ROBOT_ID_PATTERN, description="An uploaded robot's id or name.")
    ],
    cascade: CascadeQuery = False,
) -> Response:
    """Built-in and bundled robots ship with ident and cannot be deleted (409). The estimates
    run on the robot are deleted with it when ``cascade`` is true (queued or running ones
    cancelled first); otherwise they are named in a 409."""
    robot_id, source, _row = resolve_robot(storage, robot_id, principal)
    if source != "uploaded":
        raise Conflict(
            f"robot {robot_id!r} is {source} (it ships with ident) and cannot be deleted; "
            "only uploaded robots can"
        )
    users = storage.jobs_using_robot(robot_id)
    delete_jobs_of(storage, runner, users, f"robot {robot_id!r}", cascade)
    storage.delete_robot(robot_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


def _parse_json_field(text: str | None, what: str, limits: Limits):
    """A form field's JSON (None when empty), within the JSON limits of the bodies (422)."""
    if text is None or text.strip() == "":
        return None
    try:
        return jsonsafe.loads(
            text,
            max_bytes=limits.max_json_body_bytes,
            max_depth=limits.max_json_depth,
            max_members=limits.max_json_members,
        )
    except jsonsafe.JSONLimitError as exc:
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
    principal: PrincipalDep,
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
    name: Annotated[
        str | None,
        Form(
            pattern=ROBOT_ID_PATTERN,
            description="The robot's name (default: the URDF's), unique among the robots of "
            "the key that uploads it (409 on a duplicate): every robot field takes it in place "
            "of the id. A built-in robot's id or an id-like rob-... is refused.",
        ),
    ] = None,
    gravity: Annotated[
        str | None, Form(description="Gravity in the root frame as JSON [gx, gy, gz], m/s².")
    ] = None,
) -> RobotOut:
    owner = owner_name(principal)
    if name:
        check_name_free(storage, name, owner)
    sensor_spec = sensor_description(_parse_json_field(sensor, "sensor", settings.limits) or {})
    grav = _parse_json_field(gravity, "gravity", settings.limits)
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
    try:
        check_name_free(storage, robot.name[:200], owner, given=bool(name))
    except Conflict:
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
        owner_key=owner,
    )
    try:
        with storage.session() as s:
            s.add(row)
    except IntegrityError:  # the same name, uploaded at the same time
        storage.drop_unused_urdf(staged.sha256)
        check_name_free(storage, row.name, owner, given=bool(name))
        raise
    return located(response, robot_out(robot, row.id, "uploaded", row.created_at), "/robots")


def check_name_free(storage, name: str, owner: str | None, *, given: bool = True) -> None:
    """:class:`Conflict` if an uploaded robot of ``owner`` has ``name`` (names are unique per
    owner); a ``given`` name that is a shipped robot's id or looks like an uploaded robot's id
    is refused too (either would hide the robot: lookups go by id first)."""
    if given and source_of(name) is not None:
        raise Conflict(f"{name!r} is the id of a {source_of(name)} robot; give another name")
    if given and re.match(ID_PATTERN, name):
        raise BadRequest(f"name {name!r} looks like a robot id; give another name")
    with storage.session() as s:
        taken = s.scalars(
            select(RobotRow.id).where(RobotRow.name == name, same_owner(RobotRow.owner_key, owner))
        ).first()
    if taken is not None:
        raise Conflict(
            f"a robot named {name!r} exists ({taken}); give another name, or DELETE "
            f"/robots/{taken} first"
        )
