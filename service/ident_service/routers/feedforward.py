"""``POST /estimates/{id}/feedforward``: the PD+ feedforward table of an estimate."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from fastapi import APIRouter, Path
from fastapi.responses import JSONResponse, Response

from ident import feedforward as ff
from ident_service.deps import ApiKeyDep, PrincipalDep, SettingsDep, StorageDep
from ident_service.errors import BadRequest
from ident_service.json_body import JSONRoute, checked_before_the_body
from ident_service.robots import get_robot
from ident_service.routers.estimates import _get_job, estimate_of, visible_job_first
from ident_service.schemas import ID_PATTERN, Error, FeedforwardOut, FeedforwardRequest

router = APIRouter(
    prefix="/estimates", tags=["feedforward"], dependencies=[ApiKeyDep], route_class=JSONRoute
)


def table_rows(traj, rate: float | None) -> float:
    """Rows of the table a trajectory asks for (a table without a rate keeps its own times)."""
    if traj.kind == "paper":
        return 6.0 * traj.repeats * (rate or 1000.0) + 1
    if traj.kind == "quintic":
        return traj.duration * (rate or 1000.0) + 1
    if rate is None:
        return float(len(traj.t))
    return max(traj.t[-1] - traj.t[0], 0.0) * rate + 1


def check_rows(traj, rate: float | None, limit: int) -> None:
    """:class:`BadRequest` when the table, in or out, has more than ``limit`` rows."""
    rows = max(table_rows(traj, rate), float(len(getattr(traj, "t", ()))))
    if rows > limit:
        raise BadRequest(
            f"the table would have {rows:.0f} rows, more than {limit} (IDENT_MAX_REQUEST_ROWS); "
            "lower the rate or send fewer samples"
        )


def _recorded(estimate: dict, robot, robot_id: str):
    """``robot`` with the estimate's recorded sensor and gravity (G^ is under the gravity of
    the identification); a robot of another fingerprint is a 422 naming both."""
    from ident.estimation import Estimate
    from ident.identification.provenance import check_robot, recorded_robot

    check_robot(estimate, robot, given=robot_id)
    return recorded_robot(robot, Estimate.from_dict(estimate))


@router.post(
    "/{job_id}/feedforward",
    response_model=FeedforwardOut,
    responses={
        200: {
            "content": {"text/csv": {}},
            "description": "The table as JSON, or CSV with format=csv.",
        },
        404: {"model": Error},
        409: {"model": Error},
        422: {
            "model": Error,
            "description": "Invalid trajectory, or alpha not deducible from beta.",
        },
    },
    summary="PD+ feedforward table tau_ff = M^ ddq_d + C^ dq_d + G^ along a trajectory",
)
@checked_before_the_body(visible_job_first)
def feedforward_table(
    body: FeedforwardRequest,
    storage: StorageDep,
    settings: SettingsDep,
    principal: PrincipalDep,
    job_id: Annotated[str, Path(pattern=ID_PATTERN)],
) -> Response:
    estimate = estimate_of(storage, job_id, principal)
    job = _get_job(storage, job_id, principal)
    robot_id = body.robot or job.request.get("robot") or estimate.get("robot")
    if isinstance(robot_id, dict):
        robot_id = robot_id.get("name")
    if not robot_id:
        raise BadRequest("the estimate names no robot; pass 'robot' in the request")
    robot = _recorded(estimate, get_robot(storage, str(robot_id), principal), str(robot_id))
    rate = body.rate
    traj = body.trajectory
    check_rows(traj, rate, settings.limits.max_request_rows)  # before any table is made
    if traj.kind == "table":
        q = (
            np.asarray(traj.q, dtype=float)
            if all(len(r) == len(traj.q[0]) for r in traj.q)
            else None
        )
        if q is None or q.shape[0] != len(traj.t):
            raise BadRequest(f"table: q must be {len(traj.t)} rows of equal length, like t")
    # the library's one reading of a trajectory's words, as `ident feedforward --trajectory`
    desired = ff.desired_from_words(traj.model_dump(), robot.n_joints, rate=rate)
    if desired.n_joints != robot.n_joints:
        raise BadRequest(
            f"the trajectory has {desired.n_joints} joints, robot {robot.name!r} has "
            f"{robot.n_joints}"
        )
    model = ff.torque_model_from_estimate(estimate, robot)
    table = ff.feedforward_table(robot, model, desired)
    if body.format == "csv":
        return Response(table.to_csv(), media_type="text/csv")
    return JSONResponse(table.to_dict())
