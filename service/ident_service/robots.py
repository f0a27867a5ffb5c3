"""Robots the service knows: built-ins, bundled URDFs, and uploaded URDFs.

A robot travels to worker processes as a small picklable *spec* (a dict), rebuilt there with
:func:`build_robot`; the URDF path in a spec is always a blob-store path made by the service.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select

from ident.robot import BUILTIN_ROBOTS, Robot, Sensor, bundled_urdfs, load_robot
from ident_service.errors import NotFound
from ident_service.storage import RobotRow, Storage


def sensor_to_dict(sensor: Sensor) -> dict[str, Any]:
    return {
        "rotation": np.asarray(sensor.rotation).tolist(),
        "translation": np.asarray(sensor.translation).tolist(),
        "axes": list(sensor.axes),
        "sign": int(sensor.sign),
    }


def sensor_from_dict(data: dict[str, Any]) -> Sensor:
    return Sensor(
        rotation=data.get("rotation", np.eye(3)),
        translation=data.get("translation", (0.0, 0.0, 0.0)),
        axes=tuple(data.get("axes", ("fx", "fy", "fz", "tx", "ty", "tz"))),
        sign=int(data.get("sign", 1)),
    )


@lru_cache(maxsize=64)
def _build_cached(kind: str, name: str, path: str, sensor_key: str, gravity: tuple) -> Robot:
    import json

    if kind in ("builtin", "bundled"):
        return load_robot(name)
    from ident.robot.urdf import from_urdf

    return from_urdf(
        Path(path), sensor=sensor_from_dict(json.loads(sensor_key)), gravity=gravity, name=name
    )


def build_robot(spec: dict[str, Any]) -> Robot:
    """The :class:`Robot` of a spec made by :func:`robot_spec` (cached per process)."""
    import json

    return _build_cached(
        spec["kind"],
        spec["name"],
        spec.get("path", ""),
        json.dumps(spec.get("sensor", {}), sort_keys=True),
        tuple(spec.get("gravity", (0.0, 0.0, -9.81))),
    )


def builtin_ids() -> list[str]:
    return [*BUILTIN_ROBOTS, *(stem for stem in bundled_urdfs() if stem not in BUILTIN_ROBOTS)]


def source_of(robot_id: str) -> str | None:
    """``builtin`` or ``bundled`` for the id of a robot that ships with ident, else None."""
    if robot_id in BUILTIN_ROBOTS:
        return "builtin"
    if robot_id in bundled_urdfs():
        return "bundled"
    return None


def uploaded_row(storage: Storage, ref: str) -> RobotRow | None:
    """The uploaded robot whose id is ``ref``, else the one named ``ref`` (names are unique)."""
    with storage.session() as s:
        row = s.get(RobotRow, ref)
        if row is None:
            row = s.scalars(select(RobotRow).where(RobotRow.name == ref).limit(1)).first()
        return row


def resolve_robot(storage: Storage, ref: str) -> tuple[str, str, RobotRow | None]:
    """The id, source and (uploaded robots) row of the robot ``ref`` names: an id first, else
    an uploaded robot's name.

    Raises
    ------
    NotFound
        If ``ref`` is neither.
    """
    source = source_of(ref)
    if source is not None:
        return ref, source, None
    row = uploaded_row(storage, ref)
    if row is None:
        raise NotFound(
            f"unknown robot {ref!r}: expected a built-in ({', '.join(builtin_ids())}), or the "
            "id or name of an uploaded robot (GET /robots)"
        )
    return row.id, "uploaded", row


def robot_spec(storage: Storage, robot_id: str) -> dict[str, Any]:
    """The spec of a robot id or uploaded robot's name; :class:`NotFound` if there is none."""
    robot_id, source, row = resolve_robot(storage, robot_id)
    if row is None:
        return {"kind": source, "name": robot_id, "id": robot_id}
    return {
        "kind": "urdf",
        "id": row.id,
        "name": row.name,
        "path": str(storage.blobs.path(row.urdf_sha256, ".urdf")),
        "sensor": row.sensor,
        "gravity": list(row.gravity),
    }


def get_robot(storage: Storage, robot_id: str) -> Robot:
    """The :class:`Robot` of a robot id or uploaded robot's name (raises :class:`NotFound`
    or ``RobotError``)."""
    return build_robot(robot_spec(storage, robot_id))
