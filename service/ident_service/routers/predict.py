"""``POST /estimates/{id}/predict``: what an estimate predicts a stored log measured."""

from __future__ import annotations

import io
from pathlib import Path as FilePath
from typing import Annotated

from fastapi import APIRouter, Path
from fastapi.responses import JSONResponse, Response

from ident.errors import IdentError
from ident_service.deps import ApiKeyDep, PrincipalDep, SettingsDep, StorageDep
from ident_service.errors import BadRequest, NotFound
from ident_service.json_body import JSONRoute, checked_before_the_body
from ident_service.logs_store import scrub
from ident_service.mapping import log_mapping, merge_mounts, mount_words, mounted
from ident_service.ownership import may_see
from ident_service.robots import get_robot
from ident_service.routers.estimates import _get_job, estimate_of, visible_job_first
from ident_service.schemas import ID_PATTERN, Error, PredictionOut, PredictRequest
from ident_service.storage import LogRow

router = APIRouter(
    prefix="/estimates", tags=["predict"], dependencies=[ApiKeyDep], route_class=JSONRoute
)


@router.post(
    "/{job_id}/predict",
    response_model=PredictionOut,
    responses={
        200: {
            "content": {"text/csv": {}},
            "description": "CSV (t, then the measured names; the default) or JSON.",
        },
        404: {"model": Error},
        409: {"model": Error},
        422: {"model": Error, "description": "Options, log or robot that do not fit."},
    },
    summary="The model's prediction of what a log measured, at its stamps (`ident predict`)",
)
@checked_before_the_body(visible_job_first)
def predict_log(
    body: PredictRequest,
    storage: StorageDep,
    settings: SettingsDep,
    principal: PrincipalDep,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
) -> Response:
    """``t`` and the measured names (``fx``..``tz`` on the sensor's axes, ``tau_<joint>``), one
    row per stamp of the log, from its accelerations or a zero-phase derivative of its
    velocities (local quadratic fits on the true stamps, ``derivative_window`` s).

    The robot, sensor and gravity are the estimate's (its record: the job's robot, or the
    robot an imported estimate names, with the sensor and gravity it was identified with); the
    request's options are taken on top of them (a pose replacing the pose) and reported, one
    per line, in the ``X-Ident-Overrides`` header; a robot of other kinematics is a 422 naming
    both. The mapping is the log's (the one it was uploaded with), the request's on top.
    """
    from ident.estimation import Estimate
    from ident.identification import predict_measurements
    from ident.identification.prediction import check_estimate
    from ident.ingest import write_table

    estimate = Estimate.from_dict(estimate_of(storage, job_id, principal))
    request = body.model_dump()
    job = _get_job(storage, job_id, principal).request
    robot, overrides = _robot(storage, estimate, job, request, principal)
    check_estimate(estimate, robot)
    with storage.session() as s:
        row = s.get(LogRow, body.log_id)
    if row is None or not may_see(principal, row.owner_key):
        raise NotFound(f"no log {body.log_id!r}; upload it with POST /logs first")
    samples = (row.summary.get("log") or {}).get("samples") or 0
    max_rows = settings.limits.max_request_rows
    if samples > max_rows:
        raise BadRequest(
            f"the log has {samples} samples, more than the {max_rows} rows of a response; "
            "predict it with `ident predict`"
        )
    path = storage.blobs.path(row.sha256, f".{row.format}")
    try:
        log = log_mapping(row.summary.get("mapping"), request).read(path, robot=robot)
        prediction = predict_measurements(
            estimate, robot, log, derivative_window=body.derivative_window, filter=body.filter
        )
    except IdentError as exc:  # server paths never leave
        raise type(exc)(scrub(str(exc), FilePath(path), row.filename)) from None
    headers = {"X-Ident-Overrides": "; ".join(overrides)} if overrides else None
    if body.format == "csv":
        text = io.StringIO()
        write_table(text, *prediction.table())
        return Response(text.getvalue(), media_type="text/csv", headers=headers)
    return JSONResponse(
        PredictionOut(
            names=list(prediction.names),
            t=prediction.t.tolist(),
            values=prediction.values.tolist(),
            accelerations=prediction.accelerations,
        ).model_dump(),
        headers=headers,
    )


def _robot(storage, estimate, job: dict, request: dict, viewer):
    """The robot of a prediction and the override lines (see :func:`predict_log`)."""
    from ident.identification.provenance import recorded_spec, robot_for_estimate
    from ident.robot import RobotMount

    robot_id = request.get("robot") or (None if job.get("imported") else job.get("robot"))
    if not estimate.provenance:  # an estimate from before the record: the job's mount
        if not robot_id:
            raise BadRequest("the estimate was imported: say which robot it is with 'robot'")
        mount = merge_mounts(mount_words(job), mount_words(request))
        return mounted(get_robot(storage, robot_id, viewer), mount), []
    if robot_id is None:
        spec = recorded_spec(estimate)
        if spec is None:
            raise BadRequest("the estimate names no robot: say which robot it is with 'robot'")
        try:
            get_robot(storage, spec, viewer)
        except NotFound:
            raise BadRequest(
                f"the estimate's robot {spec!r} is not a robot of this service: say which robot "
                "it is with 'robot'"
            ) from None
    mount = RobotMount.parse(**mount_words(request))
    applied = robot_for_estimate(
        estimate, robot_id, mount, load=lambda spec: get_robot(storage, spec, viewer)
    )
    return applied.robot, applied.overrides
