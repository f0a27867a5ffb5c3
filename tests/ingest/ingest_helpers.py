"""Shared builders for the ingestion tests: analytic streams and reference decoders."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ident.ingest import JointStream, WrenchStream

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
