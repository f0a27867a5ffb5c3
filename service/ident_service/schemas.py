"""Request and response schemas of the HTTP API (separate from the library's types)."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ident.identification.options import OPTION
from ident.identification.words import (
    DEFAULT_DERIVATIVE_WINDOW,
    DEFAULT_FILTER,
    FILTER_PATTERN,
    FILTERED,
    FORMS,
    METHOD_NAMES,
    MODEL_NAMES,
    RESAMPLINGS,
    SELECTIONS,
)

ID_PATTERN = r"^[a-z]{3}-[0-9a-f]{16}$"
ROBOT_ID_PATTERN = r"^[A-Za-z0-9_.-]{1,64}$"
#: What a robot field takes: a robot id, or the name of an uploaded robot.
ROBOT_REF_DESCRIPTION = (
    "A robot id from GET /robots, or an uploaded robot's name (looked up by id first)."
)
FloatList = list[float]
NEXT_CURSOR_DESCRIPTION = (
    "Pass as `cursor` for the next page (same filters); null on the last page. Opaque."
)


class Strict(BaseModel):
    """Base of every request body: unknown fields and NaN or infinite numbers are refused."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class FieldError(BaseModel):
    """One invalid field of a request (validation errors only)."""

    loc: list[str] = Field(description="Where: body, query or path, then the field names.")
    msg: str
    type: str


class Error(BaseModel):
    """Every error answer (4xx and 5xx)."""

    detail: str = Field(description="What was expected and what arrived (cut to a few hundred "
                        "characters, without server paths).")  # fmt: skip
    error: str = Field(description="Error class, e.g. LogError, NotFound, ValidationError.")
    errors: list[FieldError] | None = Field(
        None, description="Each invalid field, for validation errors (422)."
    )


class Health(BaseModel):
    """Readiness: ``ok`` when the database answers and the job runner runs (else 503 with the
    failing check); ``GET /health/live`` is liveness alone."""

    status: Literal["ok", "unavailable"] = "ok"
    version: str
    database: str = Field(description="Database dialect, e.g. sqlite.")
    jobs_running: int
    jobs_queued: int
    checks: dict[str, str] = Field(
        default_factory=dict,
        description="Each readiness check: 'ok' or why not (database: a SELECT 1; workers: the "
        "job runner's thread).",
    )


class Liveness(BaseModel):
    status: Literal["ok"] = "ok"
    version: str


# -- robots ------------------------------------------------------------------------------------


class SensorOut(BaseModel):
    """A robot's sensor in the one sensor schema (``SensorSpec``, ``ident identify --sensor
    FILE``): its pose (``xyz`` m, ``rpy`` URDF roll-pitch-yaw rad, in the root frame), sign and
    measured axes."""

    xyz: FloatList
    rpy: FloatList
    sign: int
    axes: list[str]


class RobotOut(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": "planar3",
                    "name": "planar3",
                    "source": "builtin",
                    "n_joints": 3,
                    "joint_names": ["joint1", "joint2", "joint3"],
                    "joint_kinds": ["revolute", "revolute", "revolute"],
                    "gravity": [0, 0, -9.81],
                    "sensor": {
                        "xyz": [0, 0, 0],
                        "rpy": [0, 0, 0],
                        "sign": 1,
                        "axes": ["fx", "fy", "tz"],
                    },
                    "known": {"my1": 0.0, "my2": 0.0, "my3": 0.0},
                    "has_nominal": True,
                    "created_at": None,
                }
            ]
        }
    )

    id: str
    name: str
    source: Literal["builtin", "bundled", "uploaded"]
    n_joints: int
    joint_names: list[str]
    joint_kinds: list[str]
    gravity: FloatList
    sensor: SensorOut
    known: dict[str, float]
    has_nominal: bool
    created_at: dt.datetime | None = None


class RobotList(BaseModel):
    """A page of robots: built-ins, then bundled URDFs, then uploaded robots, oldest first."""

    items: list[RobotOut]
    total: int = Field(description="Robots that match the filters, on every page.")
    next_cursor: str | None = Field(None, description=NEXT_CURSOR_DESCRIPTION)


# -- mapping and mount options (the CLI's --columns ... --gravity) ------------------------------

Axis = Literal["fx", "fy", "fz", "tx", "ty", "tz"]
LINK_PATTERN = r"^[A-Za-z0-9_.:/-]{1,128}$"
TOPIC_PATTERN = r"^[^\s]{1,256}$"
COLUMNS_DESCRIPTION = (
    "Which CSV column holds which role, as `ident identify --columns`: "
    "'q={joint}_pos,dq={joint}_vel,tau={joint}_effort' ({joint}: the URDF joint name; {i}/{j}: "
    "its 0/1-based index), plain names for the time and wrench axes ('t=time,fx=force.x'), a "
    'preset (ur_rtde, rostopic), or the same as an object {"q": "{joint}_pos"}.'
)


class SensorSpec(Strict):
    """A sensor description, as the file of `ident identify --sensor FILE` (every key optional;
    what is not given keeps the robot's sensor)."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={
            "examples": [{"xyz": [0, 0, -0.05], "rpy": [0, 0, 3.14159], "sign": -1}]
        },
    )

    xyz: FloatList | None = Field(
        None, min_length=3, max_length=3, description="Sensor origin in the root frame, m."
    )
    rpy: FloatList | None = Field(
        None, min_length=3, max_length=3, description="Orientation, URDF roll-pitch-yaw, rad."
    )
    frame: str | None = Field(
        None,
        pattern=LINK_PATTERN,
        description="A URDF link fixed to the root (instead of xyz/rpy).",
    )
    sign: Literal[1, -1] | None = Field(
        None, description="-1: the sensor reports the wrench it exerts on the robot."
    )
    axes: list[Axis] | None = Field(None, min_length=1, max_length=6, description="Measured axes.")


class MappingOptions(Strict):
    """Where the roles are in a log file: the same words as the CLI's mapping options."""

    columns: (
        str
        | dict[Annotated[str, Field(max_length=32)], Annotated[str, Field(max_length=256)]]
        | None
    ) = Field(None, description=COLUMNS_DESCRIPTION)
    joint_topic: str | None = Field(
        None,
        pattern=TOPIC_PATTERN,
        description="MCAP topic of the JointState messages (default: the only one).",
    )
    wrench_topic: str | None = Field(
        None,
        pattern=TOPIC_PATTERN,
        description="MCAP topic of the WrenchStamped messages (default: the only one; none: "
        "joint data only).",
    )
    time_source: Literal["header", "log"] | None = Field(
        None, description="MCAP stamps: header.stamp (default) or the log time."
    )

    @field_validator("columns")
    @classmethod
    def _columns_size(cls, value):
        if isinstance(value, str) and len(value) > 2048:
            raise ValueError("columns must be at most 2048 characters")
        if isinstance(value, dict) and len(value) > 64:
            raise ValueError("columns must have at most 64 entries")
        return value


class MountOptions(Strict):
    """How the robot stands on its sensor: `--sensor`, `--sensor-frame`, `--gravity`."""

    sensor: SensorSpec | None = Field(None, description="The sensor's pose, sign and axes.")
    sensor_frame: str | None = Field(
        None,
        pattern=LINK_PATTERN,
        description="URDF link whose frame is the sensor frame (as a WrenchStamped frame_id "
        "names it); it must be fixed to the robot's root.",
    )
    gravity: FloatList | None = Field(
        None, min_length=3, max_length=3, description="Gravity in the root frame, m/s²."
    )


# -- logs --------------------------------------------------------------------------------------


class LogOut(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": "log-3f9c2a1b7d4e5f60",
                    "sha256": "9f" * 32,
                    "format": "mcap",
                    "filename": "planar3_excitation.mcap",
                    "size": 812345,
                    "summary": {"format": "mcap", "topics": []},
                    "created_at": "2026-12-13T01:00:00Z",
                }
            ]
        }
    )

    id: str
    sha256: str
    format: Literal["csv", "mcap", "zip"] = Field(
        description="csv, mcap, or zip (a zipped rosbag2 folder: MCAP or sqlite3 storage, "
        "split or not)."
    )
    filename: str = Field(description="The uploaded file's name, for display only.")
    size: int = Field(description="Bytes.")
    summary: dict[str, Any] = Field(description="What `ident inspect` reports for the file.")
    mapping: dict[str, Any] = Field(
        default_factory=dict,
        description="The log's mapping options (columns, joint_topic, wrench_topic, "
        "time_source) given at upload; estimates use them unless they give their own.",
    )
    created_at: dt.datetime


class LogList(BaseModel):
    """A page of logs, newest first."""

    items: list[LogOut]
    total: int = Field(description="Logs that match the filters, on every page.")
    next_cursor: str | None = Field(None, description=NEXT_CURSOR_DESCRIPTION)


# -- estimates ---------------------------------------------------------------------------------

Method = Literal[METHOD_NAMES]


def from_table(name: str, front: str = "http", **constraints: Any) -> Any:
    """A field with the default and the help of option ``name`` of the one table
    (:data:`ident.identification.options.OPTIONS`); ``constraints`` as :func:`Field`'s (a
    ``default_factory`` for an empty mapping)."""
    option = OPTION[name]
    if "default_factory" not in constraints:
        constraints["default"] = option.default_in(front)
    constraints.setdefault("description", option.http_description())
    return Field(**constraints)


class RowOptions(Strict):
    """What the rows are made of, as ``ident identify``: model, joint side, stamps and gaps.

    The identification layer (``RowSpec.parse``) reads these words; what it refuses (friction
    or armature asked of the wrench model, which cannot see joint friction) is a 422 here and a
    4400 close code on the websocket. Defaults and help: the one table of options
    (:mod:`ident.identification.options`).
    """

    model: Literal[MODEL_NAMES] = from_table("model")
    static_threshold: float = from_table("static_threshold", gt=0, le=1e3)
    friction: str | None = from_table(
        "friction", max_length=64, pattern=r"^[a-z:0-9.eE+-]+(,[a-z:0-9.eE+-]+)*$"
    )
    armature: bool | None = from_table("armature")
    resample: Literal[RESAMPLINGS] = from_table("resample")
    trim: float | None = from_table("trim", ge=0, le=1e6)
    max_gap: float | None = from_table("max_gap", gt=0, le=1e6)
    filter: str | None = from_table("filter", max_length=64, pattern=FILTER_PATTERN)
    bias: bool = from_table("bias")


class EstimateRequest(RowOptions, MappingOptions, MountOptions):
    """An identification job: the same choices as ``ident identify``.

    The mapping options override the logs' own (given at upload) for every log of the job.
    """

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "log_ids": ["log-3f9c2a1b7d4e5f60"],
                    "robot": "planar3",
                    "method": "wls",
                    "form": FILTERED,
                    "filter": DEFAULT_FILTER,
                    "known": {"my1": 0.0},
                    "physical": False,
                    "report": True,
                }
            ]
        },
    )

    log_ids: list[Annotated[str, Field(pattern=ID_PATTERN)]] = Field(
        min_length=1, max_length=32, description="Ids of uploaded logs (POST /logs)."
    )
    robot: str = Field(
        pattern=ROBOT_ID_PATTERN,
        description=ROBOT_REF_DESCRIPTION + " The job records the robot's id.",
    )
    method: Method = from_table("method")
    form: Literal[FORMS] = from_table("form")
    zero_phase: bool = from_table("zero_phase")
    known: dict[Annotated[str, Field(max_length=16)], float] = from_table(
        "known", default_factory=dict
    )
    log_gravity: list[Annotated[FloatList, Field(min_length=3, max_length=3)]] | None = from_table(
        "log_gravity", max_length=32
    )
    physical: bool = from_table("physical")
    select: Literal[SELECTIONS] = from_table("select")
    prior: Literal["nominal", "none"] | None = from_table("prior")
    options: dict[Annotated[str, Field(max_length=32)], float | int | bool | str] = from_table(
        "options", default_factory=dict
    )
    validate_log_id: str | None = from_table("validate", pattern=ID_PATTERN)
    report: bool = from_table(
        "report",
        description="Make the report's figures (GET /estimates/{id}/figures/{name}): "
        "estimates.png, validation.png and residuals.png (measured vs predicted on the held-out "
        "log, else on the first log), recursive.png for recursive methods; as `ident identify "
        "--report`, whose folder also holds summary.txt.",
    )

    @model_validator(mode="after")
    def _one_gravity_per_log(self):
        if self.log_gravity is not None and len(self.log_gravity) != len(self.log_ids):
            raise ValueError(
                f"log_gravity has {len(self.log_gravity)} vectors for {len(self.log_ids)} logs: "
                "give one per log id"
            )
        return self


class PredictRequest(MappingOptions, MountOptions):
    """A prediction of what a log measured under an estimate, as `ident predict`.

    The mount options default to the estimation job's, the mapping options to the log's.
    """

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        json_schema_extra={"examples": [{"log_id": "log-3f9c2a1b7d4e5f60", "format": "csv"}]},
    )

    log_id: str = Field(pattern=ID_PATTERN, description="An uploaded log (POST /logs).")
    robot: str | None = Field(
        None,
        pattern=ROBOT_ID_PATTERN,
        description="Robot id or uploaded robot's name (default: the robot of the estimation job).",
    )
    format: Literal["csv", "json"] = "csv"
    derivative_window: float = Field(
        DEFAULT_DERIVATIVE_WINDOW,
        gt=0,
        le=10.0,
        description="Logs without accelerations: seconds spanned by the zero-phase local "
        "quadratic fits that differentiate dq on the log's true stamps.",
    )
    filter: str | None = Field(
        None,
        max_length=64,
        description="A filter (`butter:ORDER:HZ`, as `ident predict --filter`): the model's "
        "prediction low-passed by it forward and backward, to compare with a measurement "
        "low-passed alike (instead of the derivative of dq).",
        examples=["butter:4:10"],
    )


class PredictionOut(BaseModel):
    """The prediction, time-major: one row of ``values`` per stamp ``t``."""

    names: list[str] = Field(description="fx..tz (the measured axes) and/or tau_<joint>.")
    t: FloatList
    values: list[FloatList]
    accelerations: str = Field(description="Where the accelerations came from.")


JobStatus = Literal["queued", "running", "done", "failed", "interrupted", "cancelled"]
JOB_STATUS_DESCRIPTION = (
    "queued, running, done, failed, interrupted (the service stopped while the job was queued "
    "or running) or cancelled (POST /estimates/{id}/cancel); interrupted, failed and cancelled "
    "jobs can be re-run (POST /estimates/{id}/rerun)."
)
Stage = Literal["queued", "reading", "fitting", "validating", "report", "done"]


class JobProgress(BaseModel):
    """How far a job got, as its worker records it at each stage (a few times per job)."""

    stage: Stage = Field(
        description="queued, reading (the logs), fitting, validating (on the held-out log), "
        "report (drawing the figures), done; a failed, cancelled or interrupted job keeps the "
        "stage it stopped at."
    )
    fraction: float = Field(ge=0.0, le=1.0, description="Rough share of the job's work done.")


class JobOut(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": "est-0a1b2c3d4e5f6071",
                    "status": "done",
                    "progress": {"stage": "done", "fraction": 1.0},
                    "request": EstimateRequest.model_config["json_schema_extra"]["examples"][0],
                    "estimate": {
                        "robot": "planar3",
                        "names": ["Izz3", "mx3"],
                        "values": [0.333, 0.5],
                        "warnings": [],
                    },
                    "error": None,
                    "error_type": None,
                    "figures": ["wrench.png"],
                    "attempts": 1,
                    "created_at": "2026-12-13T01:00:00Z",
                    "started_at": "2026-12-13T01:00:00Z",
                    "finished_at": "2026-12-13T01:00:02Z",
                    "duration_s": 1.9,
                }
            ]
        }
    )

    id: str
    status: JobStatus = Field(description=JOB_STATUS_DESCRIPTION)
    progress: JobProgress
    request: dict[str, Any]
    estimate: dict[str, Any] | None = Field(
        None,
        description="The same JSON as `ident identify --out`; its `warnings` list holds what "
        "the sanity checks found, each `{code, message}` (codes: degrees, velocity_scale, "
        "acceleration_scale, position_limits, velocity_limits, relative_std).",
    )
    error: str | None = None
    error_type: str | None = None
    figures: list[str] = Field(
        default_factory=list, description="GET /estimates/{id}/figures/{name}."
    )
    attempts: int
    created_at: dt.datetime
    started_at: dt.datetime | None = None
    finished_at: dt.datetime | None = None
    duration_s: float | None = None


class JobList(BaseModel):
    """A page of jobs, newest first."""

    items: list[JobOut]
    total: int = Field(description="Jobs that match the filters, on every page.")
    next_cursor: str | None = Field(None, description=NEXT_CURSOR_DESCRIPTION)


# -- feedforward ---------------------------------------------------------------------------------


class PaperTrajectory(Strict):
    """The paper's maneuver: all joints 0 -> pi/2 in 3 s and back, repeated."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["paper"] = "paper"
    repeats: int = Field(2, ge=1, le=100)


class QuinticTrajectory(Strict):
    """A quintic (Eq. 22) from ``q0`` to ``q1`` in ``duration`` seconds, at rest at both ends."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["quintic"] = "quintic"
    q0: FloatList = Field(description="Start positions, rad or m (one per joint).", max_length=64)
    q1: FloatList = Field(description="End positions, rad or m.", max_length=64)
    duration: float = Field(gt=0, le=3600, description="s.")


class TableTrajectory(Strict):
    """Desired positions sampled in time; velocities and accelerations by smooth differentiation."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["table"] = "table"
    t: FloatList = Field(min_length=2, max_length=1_000_000, description="Times, s, increasing.")
    q: list[FloatList] = Field(min_length=2, max_length=1_000_000, description="Positions (N, n).")


class FeedforwardRequest(Strict):
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"trajectory": {"kind": "paper", "repeats": 2}, "rate": 100.0, "format": "json"},
                {
                    "trajectory": {
                        "kind": "quintic",
                        "q0": [0, 0, 0],
                        "q1": [1, 1, 1],
                        "duration": 3,
                    },
                    "rate": 1000.0,
                    "format": "csv",
                },
                {"trajectory": "quintic:0:1.5708:3", "rate": 1000.0, "format": "json"},
            ]
        },
    )

    trajectory: (
        Annotated[
            PaperTrajectory | QuinticTrajectory | TableTrajectory, Field(discriminator="kind")
        ]
        | Annotated[str, Field(max_length=4096)]
    ) = Field(
        description="An object (paper, quintic, table), or the text form of `ident feedforward "
        "--trajectory`: paper[:REPEATS] or quintic:Q0:Q1:DURATION (Q: one value for all joints "
        "or one per joint, comma-separated); the text is read by the library's one parser "
        "(ident.feedforward.trajectory_words) into the object."
    )

    rate: float | None = Field(
        None,
        gt=0,
        le=100_000,
        description="Output rate, Hz (default 1000; tables keep their own times).",
    )
    format: Literal["json", "csv"] = "json"
    robot: str | None = Field(
        None,
        pattern=ROBOT_ID_PATTERN,
        description="Robot id or uploaded robot's name (default: the robot of the estimation "
        "job, or the estimate's robot name).",
    )

    @field_validator("trajectory", mode="before")
    @classmethod
    def _text_form(cls, value):
        if not isinstance(value, str):
            return value
        from ident.errors import TrajectoryError
        from ident.feedforward.desired import trajectory_words

        try:
            return trajectory_words(value)
        except TrajectoryError as exc:
            raise ValueError(str(exc)) from None


class FeedforwardOut(BaseModel):
    """The PD+ feedforward table; arrays are time-major, one column per joint."""

    joint_names: list[str]
    t: FloatList
    q_d: list[FloatList]
    dq_d: list[FloatList]
    ddq_d: list[FloatList]
    tau_ff: list[FloatList]
    tau_ff_std: list[FloatList] | None = Field(
        None, description="Std of tau_ff from the estimate's covariance."
    )
    parameters: dict[str, Any] = Field(description="The torque-model parameters used.")
