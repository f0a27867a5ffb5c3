"""MCAP: round trips, the fast path against mcap-ros2-support, rosbags bags, joints by name."""

from __future__ import annotations

import io
import json
import warnings

import numpy as np
import pytest

from ident.errors import LogError, UnknownJointError
from ident.ingest import (
    JointStream,
    Log,
    LogWarning,
    WrenchStream,
    align,
    inspect_file,
    read_log,
    read_mcap_streams,
    write_log,
    write_mcap_streams,
)
from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS, WRENCH_STAMPED
from ident.robot import planar3
from tests.ingest.ingest_helpers import (
    NAMES,
    ORIGIN_NS,
    joint_stream,
    linear_wrench,
    reference_decode,
)


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_log_round_trip(tmp_path, encoding):
    js = joint_stream()
    ws = WrenchStream(
        js.t, np.random.default_rng(1).normal(size=(js.t.size, 3)), ("fx", "fy", "tz"), "test"
    )
    log = align(js, ws, metadata={"time_origin_ns": ORIGIN_NS})
    path = tmp_path / f"run_{encoding}.mcap"
    write_log(log, path, encoding=encoding)
    back = read_log(path)
    assert back.equals(log)  # t exactly too: stamps are whole nanoseconds here
    assert back.metadata["time_origin_ns"] == ORIGIN_NS
    assert back.axes == ("fx", "fy", "tz")  # NaN axes on the wire are dropped again
    if encoding == "cdr":
        assert back.metadata["fast_path_messages"] == 2 * log.n_samples


def test_fast_path_equals_mcap_ros2_decoder(tmp_path):
    """Our writer + fast decoder against mcap-ros2-support's decoder, message by message."""
    js = joint_stream(n=3000, rate=1000.0)
    ws, _, _ = linear_wrench(n=1200, rate=400.0, axes=("fx", "fy", "fz", "tx", "ty", "tz"))
    path = tmp_path / "multi_rate.mcap"
    write_mcap_streams(path, js, ws, time_origin_ns=ORIGIN_NS, chunk_size=64 << 10)
    ours_j, ours_w, meta = read_mcap_streams(path)
    ref = reference_decode(path)
    rj, rw = ref["/joint_states"], ref["/base_wrench"]
    assert meta["fast_path_messages"] == len(rj) + len(rw)
    np.testing.assert_array_equal(ours_j.t, (np.array([r[0] for r in rj]) - ORIGIN_NS) / 1e9)
    np.testing.assert_array_equal(ours_j.q, np.array([r[2].position for r in rj]))
    np.testing.assert_array_equal(ours_j.dq, np.array([r[2].velocity for r in rj]))
    np.testing.assert_array_equal(ours_j.tau, np.array([r[2].effort for r in rj]))
    assert list(ours_j.names) == list(rj[0][2].name)
    wrench = np.array(
        [
            [
                m.wrench.force.x,
                m.wrench.force.y,
                m.wrench.force.z,
                m.wrench.torque.x,
                m.wrench.torque.y,
                m.wrench.torque.z,
            ]
            for _, _, m in rw
        ]
    )
    np.testing.assert_array_equal(ours_w.values, wrench)
    # and both equal what was written
    np.testing.assert_array_equal(ours_j.q, js.q)
    np.testing.assert_array_equal(ours_w.values, ws.values)
    np.testing.assert_allclose(ours_w.t, ws.t, atol=1e-9, rtol=0)


def _write_with_mcap_ros2(path, messages):
    """messages: list of (topic, type, dict, log_time)."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as fh:
        writer = Writer(fh)
        schemas = {t: writer.register_msgdef(t, MSGDEFS[t]) for t in (JOINT_STATE, WRENCH_STAMPED)}
        for topic, type_name, msg, log_time in messages:
            writer.write_message(
                topic, schemas[type_name], msg, log_time=log_time, publish_time=log_time
            )
        writer.finish()


def test_reads_file_of_mcap_ros2_writer_with_shuffled_and_extra_joints(tmp_path):
    """Joint order changes between messages and extra joints appear: matched by name."""
    js = joint_stream(n=200, tau=False)
    rng = np.random.default_rng(3)
    messages = []
    for i in range(200):
        stamp = ORIGIN_NS + i * 1_000_000
        order = list(rng.permutation(3)) if i % 3 else [0, 1, 2]
        names = [NAMES[k] for k in order]
        position = [float(js.q[i, k]) for k in order]
        velocity = [float(js.dq[i, k]) for k in order]
        if i % 7 == 3:  # a gripper joint on the same topic, now and then
            names.append("gripper")
            position.append(0.01)
            velocity.append(0.0)
        messages.append(
            (
                "/joint_states",
                JOINT_STATE,
                {
                    "header": {"stamp": _stamp(stamp), "frame_id": "base"},
                    "name": names,
                    "position": position,
                    "velocity": velocity,
                    "effort": [],
                },
                stamp,
            )
        )
        messages.append(
            (
                "/base_wrench",
                WRENCH_STAMPED,
                {
                    "header": {"stamp": _stamp(stamp), "frame_id": "ft"},
                    "wrench": {
                        "force": {"x": float(i), "y": 2.0, "z": 3.0},
                        "torque": {"x": 4.0, "y": 5.0, "z": -float(i)},
                    },
                },
                stamp,
            )
        )
    path = tmp_path / "shuffled.mcap"
    _write_with_mcap_ros2(path, messages)
    log = read_log(path)
    assert log.joint_names == NAMES
    np.testing.assert_array_equal(log.q, js.q)
    np.testing.assert_array_equal(log.dq, js.dq)
    assert log.tau is None
    np.testing.assert_array_equal(log.wrench[:, 0], np.arange(200.0))
    assert 0 < log.metadata["fast_path_messages"] < 400
    assert log.metadata["wrench_frame_id"] == "ft"
    # the robot's order, and its sensor axes
    robot = planar3()
    flipped = read_log(path, robot=robot)
    assert flipped.axes == ("fx", "fy", "tz")
    np.testing.assert_array_equal(flipped.wrench[:, 2], -np.arange(200.0))


def test_joint_order_of_the_robot_whatever_the_message_order(tmp_path):
    js = joint_stream(n=100, names=("joint3", "joint1", "joint2"))
    ws = WrenchStream(js.t, np.ones((100, 6)), ("fx", "fy", "fz", "tx", "ty", "tz"), "t")
    path = tmp_path / "order.mcap"
    write_mcap_streams(path, js, ws)
    log = read_log(path, robot=planar3())
    assert log.joint_names == ("joint1", "joint2", "joint3")
    np.testing.assert_array_equal(log.q, js.q[:, [1, 2, 0]])
    other = planar3().replace(joints=tuple(j for j in planar3().joints))
    assert read_log(path, robot=other).n_joints == 3


def test_missing_robot_joint_is_unknown_joint_error(tmp_path):
    js = joint_stream(n=50, names=("a", "b", "c"))
    ws = WrenchStream(js.t, np.ones((50, 3)), ("fx", "fy", "tz"), "t")
    path = tmp_path / "abc.mcap"
    write_mcap_streams(path, js, ws)
    with pytest.raises(UnknownJointError, match=r"joint1.*the messages name"):
        read_log(path, robot=planar3())


def test_rosbags_written_bag_reads(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    WrenchStamped = ts.types["geometry_msgs/msg/WrenchStamped"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    Wrench, Vector3 = ts.types["geometry_msgs/msg/Wrench"], ts.types["geometry_msgs/msg/Vector3"]
    js = joint_stream(n=300)
    ws, a, b = linear_wrench(n=150, rate=500.0, axes=("fx", "fy", "fz", "tx", "ty", "tz"))
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        cj = writer.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        cw = writer.add_connection("/base_wrench", WrenchStamped.__msgtype__, typestore=ts)
        events = [(t, 0, i) for i, t in enumerate(js.t)] + [(t, 1, i) for i, t in enumerate(ws.t)]
        for t, kind, i in sorted(events):
            ns = ORIGIN_NS + round(t * 1e9)
            header = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="x")
            if kind == 0:
                msg = JointState(
                    header=header,
                    name=list(NAMES),
                    position=js.q[i],
                    velocity=js.dq[i],
                    effort=js.tau[i],
                )
                writer.write(cj, ns, ts.serialize_cdr(msg, JointState.__msgtype__))
            else:
                f, m = ws.values[i, :3], ws.values[i, 3:]
                msg = WrenchStamped(
                    header=header,
                    wrench=Wrench(
                        force=Vector3(x=f[0], y=f[1], z=f[2]),
                        torque=Vector3(x=m[0], y=m[1], z=m[2]),
                    ),
                )
                writer.write(cw, ns, ts.serialize_cdr(msg, WrenchStamped.__msgtype__))
    for source in (bag, next(bag.glob("*.mcap"))):
        log = read_log(source)
        assert log.metadata["fast_path_messages"] == 450
        keep = (js.t >= ws.t[0]) & (js.t <= ws.t[-1])
        np.testing.assert_array_equal(log.q, js.q[keep])
        np.testing.assert_array_equal(log.tau, js.tau[keep])
        # the wrench is linear in time, so interpolation onto the joint stamps is exact
        np.testing.assert_allclose(log.wrench, a + b * log.t[:, None], rtol=0, atol=1e-12)


def _be_joint_state(stamp: int, names, q, dq) -> bytes:
    from mcap_ros2._cdr import CdrWriter, EncapsulationKind

    out = io.BytesIO()
    w = CdrWriter(out, kind=EncapsulationKind.CDR_BE)
    w.write_int32(stamp // 10**9)
    w.write_uint32(stamp % 10**9)
    w.write_string("")
    w.write_uint32(len(names))
    w.write_string_array(list(names))
    for values in (q, dq, []):
        w.write_uint32(len(values))
        w.write_float64_array(list(values))
    return out.getvalue()


def test_big_endian_messages_take_the_general_path(tmp_path):
    from mcap.writer import Writer

    js = joint_stream(n=40, tau=False)
    path = tmp_path / "be.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        sj = w.register_schema(JOINT_STATE, "ros2msg", MSGDEFS[JOINT_STATE].encode())
        sw = w.register_schema(WRENCH_STAMPED, "ros2msg", MSGDEFS[WRENCH_STAMPED].encode())
        cj = w.register_channel("/joint_states", "cdr", sj)
        cw = w.register_channel("/base_wrench", "json", sw)
        for i in range(40):
            ns = ORIGIN_NS + i * 1_000_000
            w.add_message(cj, ns, _be_joint_state(ns, NAMES, js.q[i], js.dq[i]), ns)
            w.add_message(
                cw,
                ns,
                json.dumps(
                    {
                        "header": {"stamp": _stamp(ns), "frame_id": "j"},
                        "wrench": {
                            "force": {"x": 1.0, "y": i, "z": None},
                            "torque": {"x": None, "y": None, "z": 0.5},
                        },
                    }
                ).encode(),
                ns,
            )
        w.finish()
    log = read_log(path)
    assert log.metadata["fast_path_messages"] == 0
    np.testing.assert_array_equal(log.q, js.q)
    assert log.axes == ("fx", "fy", "tz")
    np.testing.assert_array_equal(log.wrench[:, 1], np.arange(40.0))


def test_gaps_split_segments_and_clock_offset(tmp_path):
    js = joint_stream(n=1000)
    keep = np.ones(1000, bool)
    keep[400:450] = False  # a 50 ms hole in the joint stream
    js = JointStream(js.t[keep], js.q[keep], js.dq[keep], None, js.tau[keep], js.names, "t")
    ws, a, b = linear_wrench(n=1000, rate=1000.0, t0=0.02)  # wrench clock 20 ms ahead
    path = tmp_path / "gap.mcap"
    write_mcap_streams(
        path, js, WrenchStream(ws.t, ws.values, ws.axes, "t"), time_origin_ns=ORIGIN_NS
    )
    log = read_log(path, clock_offset=-0.02)
    assert log.segments == ((0, 400), (400, 950))
    # after the offset, wrench(t_joint) = a + b (t_joint + 0.02)
    np.testing.assert_allclose(log.wrench, a + b * (log.t[:, None] + 0.02), atol=1e-12, rtol=0)
    assert log.metadata["alignment"]["clock_offset"] == -0.02
    assert log.metadata["alignment"]["joint_gaps"] == ((pytest.approx(0.399), pytest.approx(0.45)),)
    uniform = read_log(path, align="uniform", rate=500.0, clock_offset=-0.02)
    assert np.allclose(np.diff(uniform.t[uniform.segments[0][0] : uniform.segments[0][1]]), 0.002)
    assert len(uniform.segments) == 2


def test_header_stamps_unset_need_log_time(tmp_path):
    from mcap.writer import Writer

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped

    js = joint_stream(n=20)
    zero = np.zeros(20, np.int64)
    path = tmp_path / "nostamp.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        cj = w.register_channel(
            "/joint_states",
            "cdr",
            w.register_schema(JOINT_STATE, "ros2msg", MSGDEFS[JOINT_STATE].encode()),
        )
        cw = w.register_channel(
            "/base_wrench",
            "cdr",
            w.register_schema(WRENCH_STAMPED, "ros2msg", MSGDEFS[WRENCH_STAMPED].encode()),
        )
        jp = encode_joint_states(zero, NAMES, js.q, js.dq, js.tau)
        wp = encode_wrench_stamped(zero, np.ones((20, 6)))
        for i in range(20):
            ns = ORIGIN_NS + i * 1_000_000
            w.add_message(cj, ns, jp[i], ns)
            w.add_message(cw, ns, wp[i], ns)
        w.finish()
    with pytest.raises(LogError, match=r"duplicate time stamps.*time_source='log'"):
        read_log(path)
    log = read_log(path, time_source="log")
    np.testing.assert_allclose(log.t, np.arange(20) * 1e-3, atol=1e-12)


def test_missing_and_mistyped_topics_list_what_is_there(tmp_path):
    js = joint_stream(n=10)
    ws = WrenchStream(js.t, np.ones((10, 3)), ("fx", "fy", "tz"), "t")
    path = tmp_path / "topics.mcap"
    write_mcap_streams(path, js, ws, wrench_topic="/ft/wrench")
    with pytest.raises(LogError) as info:  # a topic named by the user must be there
        read_log(path, wrench_topic="/base_wrench")
    text = str(info.value)
    assert str(path) in text and "/ft/wrench" in text and "geometry_msgs/msg/WrenchStamped" in text
    assert "pass that topic" in text
    assert read_log(path, wrench_topic="/ft/wrench").n_samples == 10
    picked = read_log(path)  # by default the one WrenchStamped topic, whatever its name
    assert picked.metadata["wrench_topic"] == "/ft/wrench" and picked.axes == ("fx", "fy", "tz")
    with pytest.raises(LogError, match="has type 'sensor_msgs/msg/JointState'"):
        read_log(path, wrench_topic="/joint_states")


def test_partial_nan_wrench_is_refused(tmp_path):
    js = joint_stream(n=10)
    values = np.ones((10, 3))
    values[4, 1] = np.nan
    path = tmp_path / "nan.mcap"
    write_mcap_streams(path, js, WrenchStream(js.t, values, ("fx", "fy", "tz"), "t"))
    with pytest.raises(LogError, match="message 4 has fy = nan"):
        read_log(path)


def test_velocity_free_joint_states_are_differentiated(tmp_path):
    js = joint_stream(n=400)
    no_vel = JointStream(js.t, js.q, None, None, None, js.names, "t")
    path = tmp_path / "novel.mcap"
    write_mcap_streams(path, no_vel, WrenchStream(js.t, np.ones((400, 3)), ("fx", "fy", "tz"), "t"))
    with pytest.warns(LogWarning, match="differentiating"):
        log = read_log(path)
    assert "dq_source" in log.metadata
    # measured 4.1e-5 of the largest velocity
    np.testing.assert_allclose(log.dq[5:-5], js.dq[5:-5], rtol=0, atol=4e-4 * np.abs(js.dq).max())


def test_returned_log_is_read_only(tmp_path):
    js = joint_stream(n=10)
    path = tmp_path / "ro.mcap"
    write_mcap_streams(path, js, WrenchStream(js.t, np.ones((10, 3)), ("fx", "fy", "tz"), "t"))
    log = read_log(path)
    assert isinstance(log, Log)
    with pytest.raises(ValueError):
        log.q[0, 0] = 1.0


def test_unfinished_recording_warns(tmp_path):
    """An MCAP cut cleanly after a record (no footer) reads with a LogWarning."""
    from mcap.writer import CompressionType, Writer

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped

    js = joint_stream(n=30)
    path = tmp_path / "unfinished.mcap"
    fh = open(path, "wb")  # closed without finish() on purpose
    w = Writer(fh, compression=CompressionType.NONE, use_chunking=False)
    w.start(profile="ros2")
    cj = w.register_channel(
        "/joint_states",
        "cdr",
        w.register_schema(JOINT_STATE, "ros2msg", MSGDEFS[JOINT_STATE].encode()),
    )
    cw = w.register_channel(
        "/base_wrench",
        "cdr",
        w.register_schema(WRENCH_STAMPED, "ros2msg", MSGDEFS[WRENCH_STAMPED].encode()),
    )
    stamps = ORIGIN_NS + np.arange(30) * 1_000_000
    for i, (a, b) in enumerate(
        zip(
            encode_joint_states(stamps, NAMES, js.q, js.dq, None),
            encode_wrench_stamped(stamps, np.ones((30, 6))),
            strict=True,
        )
    ):
        w.add_message(cj, int(stamps[i]), a, int(stamps[i]))
        w.add_message(cw, int(stamps[i]), b, int(stamps[i]))
    fh.close()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        log = read_log(path)
    assert any("no footer" in str(x.message) for x in seen)
    np.testing.assert_array_equal(log.q, js.q)


def test_chunks_without_wanted_topics_are_skipped(tmp_path, monkeypatch):
    """A bag with a big unrelated topic: its chunks are not even decompressed."""
    from mcap.writer import Writer

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped
    from ident.ingest.mcap.records import McapScanner

    js = joint_stream(n=200)
    path = tmp_path / "camera.mcap"
    stamps = ORIGIN_NS + np.arange(200) * 1_000_000
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=4096)
        w.start(profile="ros2")
        cam = w.register_channel(
            "/camera", "cdr", w.register_schema("sensor_msgs/msg/Image", "ros2msg", b"uint8[] data")
        )
        cj = w.register_channel(
            "/joint_states",
            "cdr",
            w.register_schema(JOINT_STATE, "ros2msg", MSGDEFS[JOINT_STATE].encode()),
        )
        cw = w.register_channel(
            "/base_wrench",
            "cdr",
            w.register_schema(WRENCH_STAMPED, "ros2msg", MSGDEFS[WRENCH_STAMPED].encode()),
        )
        for i in range(300):  # 300 chunks of camera frames first
            w.add_message(cam, ORIGIN_NS - 10**9 + i, bytes(4000), ORIGIN_NS)
        jp = encode_joint_states(stamps, NAMES, js.q, js.dq, js.tau)
        wp = encode_wrench_stamped(stamps, np.ones((200, 6)))
        for i in range(200):
            w.add_message(cj, int(stamps[i]), jp[i], int(stamps[i]))
            w.add_message(cw, int(stamps[i]), wp[i], int(stamps[i]))
        w.finish()
    opened = []
    original = McapScanner._chunk
    monkeypatch.setattr(
        McapScanner,
        "_chunk",
        lambda self, body, pos: opened.append(pos) or original(self, body, pos),
    )
    log = read_log(path)
    np.testing.assert_array_equal(log.q, js.q)
    assert 0 < len(opened) < 100  # the camera chunks were skipped
    assert inspect_file(path)["topics"][0]["count"] == 300
