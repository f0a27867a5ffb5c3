"""Shared builders for the ingestion tests: analytic streams and reference decoders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ident.ingest import JointStream, WrenchStream
from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS, WRENCH_STAMPED

NAMES = ("joint1", "joint2", "joint3")
ORIGIN_NS = 1_700_000_000_123_456_789


def joint_stream(n: int = 500, rate: float = 1000.0, names=NAMES, seed: int = 0, tau=True):
    """Multi-sine joint motion: q, dq exact derivatives of each other."""
    t = np.arange(n) / rate
    k = len(names)
    w = 2 * np.pi * (0.5 + np.arange(k))[None, :]
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, k)[None, :]
    q = np.sin(w * t[:, None] + phase)
    dq = w * np.cos(w * t[:, None] + phase)
    effort = rng.normal(size=(n, k)) if tau else None
    return JointStream(t, q, dq, None, effort, tuple(names), "test")


def linear_wrench(n: int = 250, rate: float = 500.0, axes=("fx", "fy", "tz"), t0: float = 0.0):
    """A wrench linear in time (so linear interpolation is exact): w_j(t) = a_j + b_j t."""
    t = t0 + np.arange(n) / rate
    a = np.arange(1, len(axes) + 1, dtype=float)
    b = -0.5 * np.arange(1, len(axes) + 1, dtype=float)
    return WrenchStream(t, a + b * t[:, None], tuple(axes), "test"), a, b


def reference_decode(path: Path):
    """Decode an MCAP with mcap-ros2-support: {topic: [(header_ns, log_time, message), ...]}."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            stamp = decoded.header.stamp.sec * 1_000_000_000 + decoded.header.stamp.nanosec
            out.setdefault(channel.topic, []).append((stamp, message.log_time, decoded))
    return out


BAG_MESSAGES = 50
"""Messages per topic of the bags of :func:`write_cdr_bag` and :func:`write_json_bag`."""


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _joint_message(ns: int, names: list[str]) -> dict:
    return {
        "header": {"stamp": _stamp(ns), "frame_id": "base"},
        "name": names,
        "position": [0.1] * len(names),
        "velocity": [0.0] * len(names),
        "effort": [],
    }


def _wrench_message(ns: int) -> dict:
    return {
        "header": {"stamp": _stamp(ns), "frame_id": "ft"},
        "wrench": {"force": {"x": 1.0, "y": 2.0, "z": 3.0}, "torque": {"x": 0, "y": 0, "z": 0}},
    }


def write_cdr_bag(path, names_of, metadata=()):
    """A bag by mcap-ros2-support: message ``i`` of /joint_states names ``names_of(i)``."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as fh:
        writer = Writer(fh)
        joint = writer.register_msgdef(JOINT_STATE, MSGDEFS[JOINT_STATE])
        wrench = writer.register_msgdef(WRENCH_STAMPED, MSGDEFS[WRENCH_STAMPED])
        for name, data in metadata:
            writer.add_metadata(name, data)
        for i in range(BAG_MESSAGES):
            ns = ORIGIN_NS + i * 1_000_000
            writer.write_message(
                "/joint_states", joint, _joint_message(ns, names_of(i)), log_time=ns
            )
            writer.write_message("/base_wrench", wrench, _wrench_message(ns), log_time=ns)
        writer.finish()
    return path


def write_json_bag(path, names_of, metadata=()):
    """The same bag with JSON channels, by the mcap library's writer."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        writer = Writer(fh)
        writer.start(profile="", library="test")
        for name, data in metadata:
            writer.add_metadata(name, data)
        channels = {}
        for topic, type_name in (("/joint_states", JOINT_STATE), ("/base_wrench", WRENCH_STAMPED)):
            schema = writer.register_schema(type_name, "jsonschema", b"{}")
            channels[topic] = writer.register_channel(topic, "json", schema)
        for i in range(BAG_MESSAGES):
            ns = ORIGIN_NS + i * 1_000_000
            for topic, message in (
                ("/joint_states", _joint_message(ns, names_of(i))),
                ("/base_wrench", _wrench_message(ns)),
            ):
                writer.add_message(
                    channels[topic], log_time=ns, publish_time=ns, data=json.dumps(message).encode()
                )
        writer.finish()
    return path
