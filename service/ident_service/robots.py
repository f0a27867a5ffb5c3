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

from ident.limits import ReadLimits
from ident.robot import BUILTIN_ROBOTS, Robot, Sensor, bundled_urdfs, load_robot
from ident_service.errors import Conflict, NotFound
from ident_service.ownership import Viewer, may_see, owner_name, same_owner, visible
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


#: Limits a stored URDF is parsed again with: it passed the service's own when it was
#: uploaded (``IDENT_MAX_JOINTS`` may be above the library's default).
STORED_URDF_LIMITS = ReadLimits(max_joints=1 << 30)


@lru_cache(maxsize=64)
def _build_cached(kind: str, name: str, path: str, sensor_key: str, gravity: tuple) -> Robot:
    """The robot of a spec. An uploaded URDF is parsed in the isolated parser process, never
    in this one: Pinocchio's parse of a 256-joint URDF peaks at 1.1 GB, and the robot it
    leaves (plain arrays) costs a few hundred kB."""
    import json

    if kind in ("builtin", "bundled"):
        return load_robot(name)
    from ident.robot.isolated import from_urdf_isolated

    return from_urdf_isolated(
        Path(path),
        sensor=sensor_from_dict(json.loads(sensor_key)),
        gravity=gravity,
        name=name,
        limits=STORED_URDF_LIMITS,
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


def uploaded_row(storage: Storage, ref: str, viewer: Viewer) -> RobotRow | None:
    """The uploaded robot ``viewer`` sees whose id is ``ref``, else the one named ``ref``.

    Names are unique per owner: the viewer's own robot of that name first; a viewer who
    sees all (an admin, an open service) gets another owner's robot of that name when only
    one has it, and a :class:`Conflict` naming the ids when several do.
    """
    with storage.session() as s:
        row = s.get(RobotRow, ref)
        if row is not None:
            return row if may_see(viewer, row.owner_key) else None
        named = RobotRow.name == ref
        mine = same_owner(RobotRow.owner_key, owner_name(viewer))
        row = s.scalars(select(RobotRow).where(named, mine).limit(1)).first()
        if row is not None:
            return row
        rows = list(s.scalars(select(RobotRow).where(named, *visible(viewer, RobotRow.owner_key))
                              .order_by(RobotRow.created_at).limit(11)))  # fmt: skip
    if len(rows) > 1:
        ids = ", ".join(r.id for r in rows[:10])
        raise Conflict(f"several uploaded robots are named {ref!r} ({ids}); give its id")
    return rows[0] if rows else None


def resolve_robot(storage: Storage, ref: str, viewer: Viewer) -> tuple[str, str, RobotRow | None]:
    """The id, source and (uploaded robots) row of the robot ``ref`` names: an id first, else
    an uploaded robot's name, among the robots ``viewer`` sees (built-in and bundled robots:
    every viewer; uploaded ones: their owner and admins, :mod:`ident_service.ownership`).

    Raises
    ------
    NotFound
        If ``ref`` is neither (another owner's robot is not found either).
    """
    source = source_of(ref)
    if source is not None:
        return ref, source, None
    row = uploaded_row(storage, ref, viewer)
    if row is None:
        raise NotFound(
            f"unknown robot {ref!r}: expected a built-in ({', '.join(builtin_ids())}), or the "
            "id or name of an uploaded robot (GET /robots)"
        )
    return row.id, "uploaded", row


def robot_spec(storage: Storage, robot_id: str, viewer: Viewer) -> dict[str, Any]:
    """The spec of a robot id or uploaded robot's name ``viewer`` sees; :class:`NotFound` if
    there is none."""
    robot_id, source, row = resolve_robot(storage, robot_id, viewer)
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


def get_robot(storage: Storage, robot_id: str, viewer: Viewer) -> Robot:
    """The :class:`Robot` of a robot id or uploaded robot's name ``viewer`` sees (raises
    :class:`NotFound` or ``RobotError``)."""
    return build_robot(robot_spec(storage, robot_id, viewer))
