"""``/estimates``: identification jobs run in worker processes; results and figures."""

from __future__ import annotations

import re
from typing import Annotated, Any

from fastapi import APIRouter, File, Path, Query, Request, Response, UploadFile, status
from fastapi.responses import FileResponse
from sqlalchemy import func, select

from ident.identification.words import DEFAULT_SELECT
from ident_service import jsonsafe
from ident_service.deps import (
    ApiKeyDep,
    PrincipalDep,
    RunnerDep,
    SettingsDep,
    StorageDep,
    principal_of,
)
from ident_service.errors import BadRequest, Conflict, NotFound, PayloadTooLarge
from ident_service.json_body import JSONRoute
from ident_service.lifecycle import cancel_job, delete_jobs
from ident_service.location import located
from ident_service.mapping import log_mapping, mount_words, mounted
from ident_service.ownership import Viewer, may_see, owner_name, visible
from ident_service.paging import (
    CursorQuery,
    LimitQuery,
    OffsetQuery,
    check_paging,
    newest_first,
    next_cursor,
)
from ident_service.progress import clear_progress, progress_of
from ident_service.robots import get_robot, resolve_robot, robot_spec
from ident_service.schemas import (
    ID_PATTERN,
    ROBOT_ID_PATTERN,
    Error,
    EstimateRequest,
    JobList,
    JobOut,
    JobStatus,
)
from ident_service.storage import JobLogRow, JobRow, LogRow, Storage
from ident_service.storage.db import RERUNNABLE, new_id
from ident_service.storage.tables import utcnow
from ident_service.submission import check_logs
from ident_service.worker import row_spec

router = APIRouter(
    prefix="/estimates", tags=["estimates"], dependencies=[ApiKeyDep], route_class=JSONRoute
)
ERRORS = {404: {"model": Error}, 409: {"model": Error}, 422: {"model": Error}}
FIGURE_PATTERN = r"^[A-Za-z0-9_-]{1,64}\.png$"


def job_out(storage: Storage, row: JobRow) -> JobOut:
    """The answer of a job: its row, and its progress (the worker's record)."""
    return JobOut(
        id=row.id,
        status=row.status,
        progress=progress_of(row.status, storage.progress_path(row.id)),
        request=row.request,
        estimate=row.result,
        error=row.error,
        error_type=row.error_type,
        figures=list(row.figures or []),
        attempts=row.attempts,
        created_at=row.created_at,
        started_at=row.started_at,
        finished_at=row.finished_at,
        duration_s=row.duration_s,
    )


def log_entry(
    storage: Storage, s, log_id: str, request: dict[str, Any], viewer: Viewer
) -> dict[str, Any]:
    """A log for a worker: its path, and its mapping (its own with the request's on top);
    :class:`NotFound` for a log ``viewer`` does not see."""
    row = s.get(LogRow, log_id)
    if row is None or not may_see(viewer, row.owner_key):
        raise NotFound(f"no log {log_id!r}; upload it with POST /logs first")
    mapping = log_mapping(row.summary.get("mapping"), request)  # 422 on malformed words
    return {
        "id": row.id,
        "format": row.format,
        "path": str(storage.blobs.path(row.sha256, f".{row.format}")),
        "mapping": mapping.words,
    }


def job_spec(
    storage: Storage, job_id: str, request: dict[str, Any], viewer: Viewer
) -> dict[str, Any]:
    """Everything a worker needs, with paths made by the service (never by the user); the
    logs and robot must be ones ``viewer`` sees (404 otherwise)."""
    with storage.session() as s:
        logs = [log_entry(storage, s, log_id, request, viewer) for log_id in request["log_ids"]]
        validate = (
            log_entry(storage, s, request["validate_log_id"], request, viewer)
            if request.get("validate_log_id")
            else None
        )
    mount = mount_words(request)
    robot = get_robot(storage, request["robot"], viewer)
    robot = mounted(robot, mount)  # 422 on a bad sensor frame
    check_logs(robot, row_spec(request), used_logs(storage, request), request)
    return {
        "job_id": job_id,
        "robot": robot_spec(storage, request["robot"], viewer),
        "mount": mount,
        "logs": logs,
        "validate": validate,
        "method": request["method"],
        "form": request.get("form"),  # read with RowSpec.parse by the worker
        "filter": request.get("filter"),
        "zero_phase": request.get("zero_phase", False),
        "model": request.get("model", "wrench"),
        "known": request.get("known") or {},
        "physical": request.get("physical", False),
        "prior": request.get("prior"),
        "bias": request.get("bias", False),
        "trim": request.get("trim"),
        "friction": request.get("friction"),
        "armature": request.get("armature"),  # None: the model's default
        "resample": request.get("resample"),
        "max_gap": request.get("max_gap"),
        "static_threshold": request.get("static_threshold"),
        "log_gravity": request.get("log_gravity"),
        "select": request.get("select", DEFAULT_SELECT),
        "options": request.get("options") or {},
        "report": request.get("report", True),
        "figures_dir": str(storage.job_dir(job_id)),
        "progress_path": str(storage.progress_path(job_id)),
    }


def used_logs(storage: Storage, request: dict[str, Any]) -> list[LogRow]:
    """The rows of the logs a job fits (the held-out log is read only to validate)."""
    with storage.session() as s:
        return [s.get(LogRow, log_id) for log_id in request["log_ids"]]


def _get_job(storage: Storage, job_id: str, viewer: Viewer) -> JobRow:
    """The job ``job_id`` if ``viewer`` sees it; :class:`NotFound` otherwise (another owner's
    job is not found either)."""
    with storage.session() as s:
        row = s.get(JobRow, job_id)
    if row is None or not may_see(viewer, row.owner_key):
        raise NotFound(f"no estimate {job_id!r}; GET /estimates lists the jobs")
    return row


def visible_job_first(request: Request) -> None:
    """The :func:`~ident_service.json_body.checked_before_the_body` check of the routes of
    one job: :class:`NotFound` before the body is read when the caller does not see the job
    (a malformed id is left to the route's own validation, a 422)."""
    job_id = request.path_params.get("job_id", "")
    if re.fullmatch(ID_PATTERN, job_id):
        _get_job(request.app.state.storage, job_id, principal_of(request))


@router.post(
    "",
    response_model=JobOut,
    status_code=status.HTTP_202_ACCEPTED,
    responses=ERRORS,
    summary="Start an identification job (runs in a worker process)",
)
def create_estimate(
    body: EstimateRequest,
    storage: StorageDep,
    runner: RunnerDep,
    settings: SettingsDep,
    principal: PrincipalDep,
    response: Response,
) -> JobOut:
    request = body.model_dump()
    # a name: the robot's id
    request["robot"] = resolve_robot(storage, request["robot"], principal)[0]
    hook = _take_test_hook(request, settings)
    check_options(request)
    row_spec(request)  # 422 on row words the identification refuses, before any job exists
    job_id = new_id("est")
    spec = job_spec(storage, job_id, request, principal)  # 404 on unknown logs, before writing
    spec["test_hook"] = hook
    row = JobRow(
        id=job_id,
        status="queued",
        request=request,
        figures=[],
        attempts=1,
        owner=runner.owner,
        heartbeat_at=utcnow(),
        owner_key=owner_name(principal),
    )
    with storage.session() as s:
        s.add(row)
        s.flush()
        for position, log_id in enumerate(body.log_ids):
            s.add(JobLogRow(job_id=job_id, position=position, log_id=log_id))
    runner.submit(job_id, spec)
    return located(response, job_out(storage, row), "/estimates")


def _take_test_hook(request: dict[str, Any], settings) -> str | None:
    """``options.test_hook`` when the test hooks are on (IDENT_TEST_HOOKS), else left as is."""
    if not settings.test_hooks or "test_hook" not in request["options"]:
        return None
    return str(request["options"].pop("test_hook"))


def check_options(request: dict[str, Any]) -> None:
    """Refuse options the method does not take (422), rather than ignore them in the worker."""
    from ident.identification import METHODS

    takes = set(METHODS[request["method"]].options)
    if request.get("physical"):
        takes |= set(METHODS["constrained"].options)
    unknown = sorted(set(request.get("options") or {}) - takes)
    if unknown:
        raise BadRequest(
            f"unknown options {unknown} for method {request['method']!r}; it takes {sorted(takes)}"
        )


@router.post(
    "/import",
    response_model=JobOut,
    status_code=status.HTTP_201_CREATED,
    responses={**ERRORS, 413: {"model": Error}},
    summary="Store an estimate made elsewhere (the JSON of `ident identify --out`)",
)
def import_estimate(
    storage: StorageDep,
    settings: SettingsDep,
    principal: PrincipalDep,
    response: Response,
    file: Annotated[UploadFile, File(description="An estimate JSON file.")],
) -> JobOut:
    from ident.identification import Estimate

    limits = settings.limits
    data = file.file.read(limits.max_estimate_bytes + 1)
    if len(data) > limits.max_estimate_bytes:
        raise PayloadTooLarge(
            f"the estimate exceeds the limit of {limits.max_estimate_bytes} bytes "
            "(IDENT_MAX_ESTIMATE_BYTES)"
        )
    try:
        document = jsonsafe.loads(
            data,
            max_bytes=len(data),
            max_depth=limits.max_json_depth,
            max_members=limits.max_json_members,
        )
    except jsonsafe.JSONLimitError as exc:
        raise BadRequest(f"the estimate must be a JSON document: {exc}") from None
    # every field's type and shape checked (an IdentError, 422, names the first wrong one)
    estimate = Estimate.from_dict(document)
    robot_name = estimate.robot
    result = estimate.to_dict()
    now = utcnow()
    row = JobRow(
        id=new_id("est"),
        status="done",
        request={"imported": True, "robot": str(robot_name) if robot_name else None},
        result=result,
        figures=[],
        attempts=0,
        started_at=now,
        finished_at=now,
        duration_s=0.0,
        owner_key=owner_name(principal),
    )
    with storage.session() as s:
        s.add(row)
    return located(response, job_out(storage, row), "/estimates")


def job_filters(storage: Storage, status: str | None, robot: str | None, viewer: Viewer) -> list:
    """The WHERE clauses of ``?status=`` and ``?robot=`` (a robot's id or name; imported
    estimates match the robot name they carry), and of the jobs ``viewer`` sees."""
    clauses = visible(viewer, JobRow.owner_key)
    if status is not None:
        clauses.append(JobRow.status == status)
    if robot is not None:
        names = {robot}
        try:
            names.add(resolve_robot(storage, robot, viewer)[0])
        except NotFound:
            pass  # no such robot now: still the estimates that name it
        clauses.append(JobRow.request["robot"].as_string().in_(sorted(names)))
    return clauses


@router.get("", response_model=JobList, responses=ERRORS, summary="Estimation jobs, newest first")
def list_estimates(
    storage: StorageDep,
    runner: RunnerDep,
    principal: PrincipalDep,
    status: Annotated[JobStatus | None, Query(description="Only jobs of this status.")] = None,
    robot: Annotated[
        str | None,
        Query(pattern=ROBOT_ID_PATTERN, description="Only jobs of this robot (id or name)."),
    ] = None,
    limit: LimitQuery = 100,
    offset: OffsetQuery = 0,
    cursor: CursorQuery = None,
) -> JobList:
    check_paging(cursor, offset)
    where = job_filters(storage, status, robot, principal)
    page = newest_first(select(JobRow).where(*where), JobRow, "estimates", cursor)
    with storage.session() as s:
        total = s.scalar(select(func.count()).select_from(JobRow).where(*where)) or 0
        rows = list(s.scalars(page.offset(offset).limit(limit + 1)))
    return JobList(
        items=[job_out(storage, r) for r in rows[:limit]],
        total=total,
        next_cursor=next_cursor("estimates", rows, limit),
    )


@router.get(
    "/{job_id}", response_model=JobOut, responses=ERRORS, summary="A job's status and estimate"
)
def read_estimate(
    storage: StorageDep,
    runner: RunnerDep,
    principal: PrincipalDep,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
) -> JobOut:
    return job_out(storage, _get_job(storage, job_id, principal))


@router.delete(
    "/{job_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    response_class=Response,
    responses={204: {"description": "Deleted, with its figures."}, **ERRORS},
    summary="Delete a job and its figures (a queued or running job is cancelled first)",
)
def delete_estimate(
    storage: StorageDep,
    runner: RunnerDep,
    principal: PrincipalDep,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
) -> Response:
    _get_job(storage, job_id, principal)  # 404 for an unknown id
    delete_jobs(storage, runner, [job_id])
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.post(
    "/{job_id}/cancel",
    response_model=JobOut,
    responses=ERRORS,
    summary="Cancel a queued or running job (a running job's worker is stopped)",
)
def cancel_estimate(
    storage: StorageDep,
    runner: RunnerDep,
    principal: PrincipalDep,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
) -> JobOut:
    """A queued job never runs; a running job's worker process is stopped (at once on the
    server process that runs it, at its next heartbeat through another). The job is then
    ``cancelled``, keeps the stage it reached in ``progress``, and can be re-run; a finished
    job is a 409."""
    row = _get_job(storage, job_id, principal)
    if not cancel_job(storage, runner, job_id):
        row = _get_job(storage, job_id, principal)
        raise Conflict(
            f"estimate {job_id!r} is {row.status}; only queued or running jobs are cancelled"
        )
    return job_out(storage, _get_job(storage, row.id, principal))


@router.post(
    "/{job_id}/rerun",
    response_model=JobOut,
    status_code=status.HTTP_202_ACCEPTED,
    responses=ERRORS,
    summary="Run an interrupted, failed or cancelled job again",
)
def rerun_estimate(
    storage: StorageDep,
    runner: RunnerDep,
    principal: PrincipalDep,
    response: Response,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
) -> JobOut:
    row = _get_job(storage, job_id, principal)
    if row.request.get("imported"):
        raise Conflict(f"estimate {job_id!r} was imported, there is nothing to run")
    if row.status in RERUNNABLE:
        spec = job_spec(storage, job_id, row.request, principal)
        if storage.requeue(job_id, runner.owner):  # atomic: two re-runs cannot both start
            clear_progress(storage.progress_path(job_id))
            runner.submit(job_id, spec)
            row = _get_job(storage, job_id, principal)
            return located(response, job_out(storage, row), "/estimates")
        row = _get_job(storage, job_id, principal)
    raise Conflict(
        f"estimate {job_id!r} is {row.status}; only interrupted, failed or cancelled jobs are "
        "re-run"
    )


@router.get(
    "/{job_id}/figures/{name}",
    response_class=FileResponse,
    responses={200: {"content": {"image/png": {}}, "description": "A report figure."}, **ERRORS},
    summary="A report figure (PNG) of a finished job",
)
def read_figure(
    storage: StorageDep,
    settings: SettingsDep,
    principal: PrincipalDep,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
    name: Annotated[str, Path(pattern=FIGURE_PATTERN)],
) -> FileResponse:
    row = _get_job(storage, job_id, principal)
    if name not in (row.figures or []):
        raise NotFound(
            f"estimate {job_id!r} has no figure {name!r}; it has {list(row.figures or [])}"
        )
    path = storage.job_dir(row.id) / name  # name is one the worker recorded, checked above
    if not path.is_file():
        raise NotFound(f"figure {name!r} of {job_id!r} is missing on disk")
    return FileResponse(path, media_type="image/png")


def estimate_of(storage: Storage, job_id: str, viewer: Viewer) -> dict[str, Any]:
    """The estimate JSON of a finished job ``viewer`` sees; 404 or 409 otherwise."""
    row = _get_job(storage, job_id, viewer)
    if row.status != "done" or row.result is None:
        raise Conflict(
            f"estimate {job_id!r} is {row.status}, not done: {row.error or 'no result yet'}"
        )
    return row.result
