"""Checks of a job at submission, from the stored logs' summaries (no file is read again).

What the worker's reading would refuse half a second later (:func:`ident.identification.rows.
check_log`) is a 422 of ``POST /estimates`` instead: a log without the wrench or the torques
the model needs, without the accelerations of the ``accel`` form, without the robot's joints
or its sensor's axes. A check is made only where the summary describes the reading the job
will make: not for a mapping that names columns after the robot's joints (``{joint}``,
``{i}``), nor for a request that gives its own mapping.
"""

from __future__ import annotations

from typing import Any

from ident_service.errors import BadRequest

MAPPING_WORDS = ("columns", "joint_topic", "wrench_topic", "time_source")


def summary_applies(summary: dict[str, Any], request: dict[str, Any]) -> bool:
    """Whether the summary's reading (without a robot, the log's own mapping) is the job's."""
    if not summary.get("log") or any(request.get(w) is not None for w in MAPPING_WORDS):
        return False
    columns = (summary.get("mapping") or {}).get("columns")
    return "{" not in str(columns or "")


def problems(robot, spec, info: dict[str, Any]) -> list[str]:
    """What the log of summary ``info`` lacks for ``robot`` under row spec ``spec``."""
    found = []
    if spec.has_wrench and not info.get("has_wrench"):
        found.append(f"the {spec.model} model needs the base wrench and the log holds joint "
                     "data only: use model torque, or say where the wrench is (columns "
                     "fx=COLUMN,..., wrench_topic)")  # fmt: skip
    missing = [j for j in robot.joint_names if j not in (info.get("joints") or [])]
    if missing:
        found.append(f"the log has joints {info.get('joints')}, robot {robot.name!r} has "
                     f"{list(robot.joint_names)} (missing {missing})")  # fmt: skip
    if spec.has_wrench and info.get("has_wrench"):
        axes = [a for a in robot.sensor.axes if a not in (info.get("axes") or [])]
        if axes:
            found.append(f"the log measures the axes {info.get('axes')}, the robot's sensor "
                         f"{list(robot.sensor.axes)} (missing {axes})")  # fmt: skip
    if spec.uses_accelerations and not info.get("has_ddq"):
        found.append("the log has no joint accelerations (ddq): use the filtered form")
    if spec.has_torque and not info.get("has_tau"):
        found.append(
            f"the {spec.model} model needs joint torques (tau); the log has none "
            "(columns tau={joint}_effort, or a JointState topic with efforts)"
        )
    return found


def check_logs(robot, spec, rows: list[Any], request: dict[str, Any]) -> None:
    """:class:`BadRequest` naming each log (id) and what it lacks, if any does."""
    messages = []
    for row in rows:
        summary = row.summary or {}
        if summary_applies(summary, request):
            messages += [f"log {row.id}: {text}" for text in problems(robot, spec, summary["log"])]
    if messages:
        raise BadRequest("; ".join(messages[:5]))
