"""``POST /estimates/{id}/predict``: what an estimate predicts a stored log measured."""

from __future__ import annotations

import io
from pathlib import Path as FilePath
from typing import Annotated

from fastapi import APIRouter, Path
from fastapi.responses import JSONResponse, Response

from ident.errors import IdentError
from ident_service.deps import ApiKeyDep, SettingsDep, StorageDep
from ident_service.errors import BadRequest, NotFound
from ident_service.logs_store import scrub
from ident_service.mapping import log_mapping, merge_mounts, mount_words, mounted
from ident_service.robots import get_robot
from ident_service.routers.estimates import _get_job, estimate_of
from ident_service.schemas import ID_PATTERN, Error, PredictionOut, PredictRequest
from ident_service.storage import LogRow

router = APIRouter(prefix="/estimates", tags=["predict"], dependencies=[ApiKeyDep])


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
def predict_log(
    body: PredictRequest,
    storage: StorageDep,
    settings: SettingsDep,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
) -> Response:
    """``t`` and the measured names (``fx``..``tz`` on the sensor's axes, ``tau_<joint>``), one
    row per stamp of the log, from its accelerations or a zero-phase derivative of its
    velocities (local quadratic fits on the true stamps, ``derivative_window`` s).

    The robot, sensor and gravity default to the estimation job's (the request's options are
    taken on top of them, a pose replacing the job's pose); the mapping to the log's.
    """
    from ident.estimation import Estimate
    from ident.identification import predict_measurements
    from ident.identification.prediction import check_estimate
    from ident.ingest import write_table

    estimate = Estimate.from_dict(estimate_of(storage, job_id))
    job = _get_job(storage, job_id).request
    robot_id = body.robot or (None if job.get("imported") else job.get("robot"))
    if not robot_id:
        raise BadRequest("the estimate was imported: say which robot it is with 'robot'")
    request = body.model_dump()
    mount = merge_mounts(mount_words(job), mount_words(request))
    robot = mounted(get_robot(storage, robot_id), mount)
    check_estimate(estimate, robot)
    with storage.session() as s:
        row = s.get(LogRow, body.log_id)
    if row is None:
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
    if body.format == "csv":
        text = io.StringIO()
        write_table(text, *prediction.table())
        return Response(text.getvalue(), media_type="text/csv")
    return JSONResponse(
        PredictionOut(
            names=list(prediction.names),
            t=prediction.t.tolist(),
            values=prediction.values.tolist(),
            accelerations=prediction.accelerations,
        ).model_dump()
    )
