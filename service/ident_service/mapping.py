"""The mapping and mount options of requests, read with the library's parsers.

Requests carry the CLI's mapping options (``columns``, ``joint_topic``, ``wrench_topic``,
``time_source``) and mount options (``sensor``, ``sensor_frame``, ``gravity``) under the same
names. A log keeps the mapping it was uploaded with; a job's or a prediction's own options
override it. Everything is parsed here, before a job is queued, so bad words are a 422 and
never a failed job.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ident.ingest import MAPPING_OPTIONS, LogMapping
from ident.robot import Robot, RobotMount

MOUNT_OPTIONS: tuple[str, ...] = ("sensor", "sensor_frame", "gravity")


def mapping_words(request: Mapping[str, Any]) -> dict[str, Any]:
    """The mapping options a request sets (``None`` fields left out)."""
    return {k: request[k] for k in MAPPING_OPTIONS if request.get(k) is not None}


def log_mapping(stored: Mapping[str, Any] | None, request: Mapping[str, Any]) -> LogMapping:
    """The mapping of a log: its own (from the upload) with the request's options on top.

    Raises
    ------
    InputError
        On malformed words.
    """
    return LogMapping.from_words({**(stored or {}), **mapping_words(request)})


def mount_words(request: Mapping[str, Any]) -> dict[str, Any]:
    """The mount options a request sets, as :meth:`RobotMount.parse` keywords."""
    out = {k: request[k] for k in MOUNT_OPTIONS if request.get(k) is not None}
    if "sensor" in out:
        out["sensor"] = {k: v for k, v in dict(out["sensor"]).items() if v is not None}
    return out


def mounted(robot: Robot, words: Mapping[str, Any]) -> Robot:
    """``robot`` on the sensor and under the gravity of ``words`` (:func:`mount_words`).

    Raises
    ------
    InputError, RobotError
        On malformed words, or a sensor frame that is not a link fixed to the robot's root.
    """
    return RobotMount.parse(**words).apply(robot)


_POSE = ("xyz", "rpy", "frame")


def merge_mounts(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """The mount ``base`` (e.g. a job's) with the options of ``over`` (a request's) on top.

    Sensor keys are replaced one by one; a pose in ``over`` (``xyz``/``rpy``, ``frame`` or
    ``sensor_frame``) replaces the whole pose of ``base``.
    """
    sensor = dict(base.get("sensor") or {})
    frame = base.get("sensor_frame")
    over_sensor = dict(over.get("sensor") or {})
    if any(k in over_sensor for k in _POSE) or over.get("sensor_frame") is not None:
        sensor = {k: v for k, v in sensor.items() if k not in _POSE}
        frame = None
    sensor.update(over_sensor)
    out: dict[str, Any] = {}
    if sensor:
        out["sensor"] = sensor
    frame = over.get("sensor_frame", frame)
    if frame is not None:
        out["sensor_frame"] = frame
    gravity = over.get("gravity", base.get("gravity"))
    if gravity is not None:
        out["gravity"] = gravity
    return out
