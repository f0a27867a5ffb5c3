"""Write logs as ROS 2 bags in MCAP: JointState and WrenchStamped, CDR or JSON encoded.

The CDR payloads are built for all messages at once with numpy (every message of a stream has
the same layout) and written through the ``mcap`` library's writer with the ``ros2`` profile
and ``ros2msg`` schemas, so the files read back in ROS 2 tools (and in mcap-ros2-support's
decoder, which the tests check). Stamps are integer nanoseconds: ``time_origin_ns + round(t *
1e9)``; the origin is stored in a metadata record named ``ident`` so that reading gives back
the same ``t``. Unmeasured wrench axes are written as NaN (``null`` in JSON).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.ingest.align import JointStream, WrenchStream
from ident.ingest.log import WRENCH_AXES, Log
from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped
from ident.ingest.mcap.read import IDENT_METADATA
from ident.ingest.mcap.ros_types import JOINT_STATE, JSON_SCHEMAS, MSGDEFS, WRENCH_STAMPED

ENCODINGS: tuple[str, ...] = ("cdr", "json")
_BATCH = 50_000


def _stamps(t: NDArray[np.float64], origin: int) -> NDArray[np.int64]:
    return origin + np.round(np.asarray(t) * 1e9).astype(np.int64)


def _json_numbers(values: Iterable[float]) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in values]


def _joint_json(stamp: int, names, q, dq, tau, frame_id: str) -> bytes:
    return json.dumps(
        {
            "header": {
                "stamp": {"sec": stamp // 1_000_000_000, "nanosec": stamp % 1_000_000_000},
                "frame_id": frame_id,
            },
            "name": list(names),
            "position": _json_numbers(q),
            "velocity": [] if dq is None else _json_numbers(dq),
            "effort": [] if tau is None else _json_numbers(tau),
        }
    ).encode()


def _wrench_json(stamp: int, w, frame_id: str) -> bytes:
    v = _json_numbers(w)
    return json.dumps(
        {
            "header": {
                "stamp": {"sec": stamp // 1_000_000_000, "nanosec": stamp % 1_000_000_000},
                "frame_id": frame_id,
            },
            "wrench": {
                "force": dict(zip("xyz", v[:3], strict=True)),
                "torque": dict(zip("xyz", v[3:], strict=True)),
            },
        }
    ).encode()


def full_wrench(values: NDArray[np.float64], axes: tuple[str, ...]) -> NDArray[np.float64]:
    """``(M, 6)`` wrench with NaN on the axes that are not in ``axes``."""
    out = np.full((values.shape[0], 6), np.nan)
    out[:, [WRENCH_AXES.index(a) for a in axes]] = values
    return out


def write_mcap_streams(
    path: str | os.PathLike,
    joints: JointStream,
    wrench: WrenchStream | None,
    *,
    joint_topic: str = "/joint_states",
    wrench_topic: str = "/base_wrench",
    encoding: str = "cdr",
    time_origin_ns: int = 0,
    joint_frame_id: str = "",
    wrench_frame_id: str = "ft_sensor",
    compression: str = "zstd",
    chunk_size: int = 1 << 20,
    crc: bool = True,
) -> None:
    """Write a joint stream and a wrench stream, each at its own rate, as one MCAP file.

    Parameters
    ----------
    path : path-like
    joints : JointStream
        ``t`` in s relative to ``time_origin_ns``; ``ddq`` is not stored (JointState has none).
    wrench : WrenchStream or None
        None: joint states only (no wrench topic).
    joint_topic, wrench_topic : str
    encoding : {"cdr", "json"}
    time_origin_ns : int
        Absolute time of ``t = 0``, ns since the epoch.
    joint_frame_id, wrench_frame_id : str
        ``header.frame_id`` of the messages.
    compression : {"zstd", "lz4", "none"}
    chunk_size : int
        Target uncompressed chunk size, bytes.
    crc : bool
        Write chunk CRCs (the reader checks them).
    """
    from mcap.writer import CompressionType, Writer

    if encoding not in ENCODINGS:
        raise LogError(f"MCAP encoding must be one of {ENCODINGS}, got {encoding!r}")
    kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    if compression not in kinds:
        raise LogError(f"compression must be one of {tuple(kinds)}, got {compression!r}")
    if wrench is None:
        wrench = WrenchStream(np.zeros(0), np.zeros((0, 0)), (), "")
    t_joint = _stamps(joints.t, time_origin_ns)
    t_wrench = _stamps(wrench.t, time_origin_ns)
    w6 = full_wrench(wrench.values, wrench.axes)
    with open(path, "wb") as fh:
        writer = Writer(fh, chunk_size=chunk_size, compression=kinds[compression], enable_crcs=crc)
        writer.start(profile="ros2", library="ident")
        writer.add_metadata(
            IDENT_METADATA,
            {"time_origin_ns": str(int(time_origin_ns)), "axes": ",".join(wrench.axes)},
        )
        ids = {}
        topics = [(joint_topic, JOINT_STATE)] + (
            [(wrench_topic, WRENCH_STAMPED)] if wrench.axes else []
        )
        for topic, type_name in topics:
            if encoding == "cdr":
                sid = writer.register_schema(type_name, "ros2msg", MSGDEFS[type_name].encode())
            else:
                sid = writer.register_schema(
                    type_name, "jsonschema", json.dumps(JSON_SCHEMAS[type_name]).encode()
                )
            ids[type_name] = writer.register_channel(topic, encoding, sid)
        # Interleave the two streams by stamp, batch by batch, as a recorder would.
        order = np.argsort(np.concatenate([t_joint, t_wrench]), kind="stable")
        n_joint = t_joint.size
        seq = {JOINT_STATE: 0, WRENCH_STAMPED: 0}
        for lo in range(0, order.size, _BATCH):
            part = order[lo : lo + _BATCH]
            ji, wi = part[part < n_joint], part[part >= n_joint] - n_joint
            jp = _joint_payloads(joints, t_joint, ji, encoding, joint_frame_id)
            wp = _wrench_payloads(t_wrench, w6, wi, encoding, wrench_frame_id)
            jit, wit = iter(jp), iter(wp)
            for k in part:
                if k < n_joint:
                    stamp, data, kind = int(t_joint[k]), next(jit), JOINT_STATE
                else:
                    stamp, data, kind = int(t_wrench[k - n_joint]), next(wit), WRENCH_STAMPED
                writer.add_message(
                    ids[kind], log_time=stamp, data=data, publish_time=stamp, sequence=seq[kind]
                )
                seq[kind] += 1
        writer.finish()


def _joint_payloads(joints: JointStream, stamps, idx, encoding: str, frame_id: str) -> list[bytes]:
    if idx.size == 0:
        return []
    q = joints.q[idx]
    dq = None if joints.dq is None else joints.dq[idx]
    tau = None if joints.tau is None else joints.tau[idx]
    if encoding == "cdr":
        return encode_joint_states(stamps[idx], joints.names, q, dq, tau, frame_id)
    return [
        _joint_json(
            int(stamps[i]),
            joints.names,
            q[k],
            None if dq is None else dq[k],
            None if tau is None else tau[k],
            frame_id,
        )
        for k, i in enumerate(idx)
    ]


def _wrench_payloads(stamps, w6, idx, encoding: str, frame_id: str) -> list[bytes]:
    if idx.size == 0:
        return []
    if encoding == "cdr":
        return encode_wrench_stamped(stamps[idx], w6[idx], frame_id)
    return [_wrench_json(int(stamps[i]), w6[i], frame_id) for i in idx]


def write_mcap(
    log: Log,
    path: str | os.PathLike,
    *,
    joint_topic: str = "/joint_states",
    wrench_topic: str = "/base_wrench",
    encoding: str = "cdr",
    **options,
) -> None:
    """Write a :class:`Log` as a ROS 2 bag: one JointState and one WrenchStamped per sample.

    A log of joint data only gets no wrench topic. ``ddq`` is not stored (JointState has no
    acceleration field); ``time_origin_ns`` is taken from ``log.metadata`` when present. Other
    keyword options go to :func:`write_mcap_streams`.
    """
    joints = JointStream(log.t, log.q, log.dq, None, log.tau, log.joint_names, str(path))
    wrench = WrenchStream(log.t, log.wrench, log.axes, str(path)) if log.has_wrench else None
    options.setdefault("time_origin_ns", int(log.metadata.get("time_origin_ns", 0)))
    if "wrench_frame_id" not in options and log.metadata.get("wrench_frame_id"):
        options["wrench_frame_id"] = str(log.metadata["wrench_frame_id"])
    write_mcap_streams(
        path,
        joints,
        wrench,
        joint_topic=joint_topic,
        wrench_topic=wrench_topic,
        encoding=encoding,
        **options,
    )
