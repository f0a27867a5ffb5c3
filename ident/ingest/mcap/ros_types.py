"""ROS 2 message definitions the ingestion layer reads and writes, and type-name helpers."""

from __future__ import annotations

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"

_SEP = "=" * 80 + "\n"
_HEADER = (
    _SEP
    + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + _SEP
    + "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
)

MSGDEFS: dict[str, str] = {
    JOINT_STATE: (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n" + _HEADER
    ),
    WRENCH_STAMPED: (
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n"
        + _HEADER
        + _SEP
        + "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"
        + _SEP
        + "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
    ),
}
"""``ros2msg`` schema texts in rosbag2's concatenated form (the type, then its dependencies)."""

_STAMP = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nanosec": {"type": "integer"}},
}
_HEADER_SCHEMA = {
    "type": "object",
    "properties": {"stamp": _STAMP, "frame_id": {"type": "string"}},
}
_NUMBERS = {"type": "array", "items": {"type": ["number", "null"]}}
_VECTOR3 = {
    "type": "object",
    "properties": {k: {"type": ["number", "null"]} for k in "xyz"},
}
JSON_SCHEMAS: dict[str, dict] = {
    JOINT_STATE: {
        "title": JOINT_STATE,
        "type": "object",
        "properties": {
            "header": _HEADER_SCHEMA,
            "name": {"type": "array", "items": {"type": "string"}},
            "position": _NUMBERS,
            "velocity": _NUMBERS,
            "effort": _NUMBERS,
        },
    },
    WRENCH_STAMPED: {
        "title": WRENCH_STAMPED,
        "type": "object",
        "properties": {
            "header": _HEADER_SCHEMA,
            "wrench": {
                "type": "object",
                "properties": {"force": _VECTOR3, "torque": _VECTOR3},
            },
        },
    },
}
"""JSON schemas of the JSON-encoded channels (same field names as the ROS messages)."""


def normalize_type(name: str) -> str:
    """``"sensor_msgs/JointState"`` and ``"sensor_msgs/msg/JointState"`` -> the latter."""
    parts = name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name.strip()
