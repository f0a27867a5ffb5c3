"""MCAP bags as robots record them: topics picked by type whatever their names, or named."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.errors import LogError
from ident.ingest import LogMapping, WrenchStream, inspect_file, read_log, write_mcap_streams
from tests.ingest.ingest_helpers import joint_stream

JOINTS, WRENCH = "/franka/joint_states", "/force_torque_sensor_broadcaster/wrench"


def _bag(path, n=40, encoding="cdr", **topics):
    js = joint_stream(n=n)
    ws = WrenchStream(js.t, np.arange(3 * n, dtype=float).reshape(n, 3), ("fx", "fy", "tz"), "t")
    write_mcap_streams(path, js, ws, encoding=encoding, wrench_frame_id="ft_link", **topics)
    return js, ws


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_the_only_topic_of_each_type_is_taken_whatever_its_name(tmp_path, encoding):
    path = tmp_path / "franka.mcap"
    js, ws = _bag(path, encoding=encoding, joint_topic=JOINTS, wrench_topic=WRENCH)
    log = read_log(path)
    assert log.metadata["joint_topic"] == JOINTS and log.metadata["wrench_topic"] == WRENCH
    np.testing.assert_array_equal(log.q, js.q)
    np.testing.assert_array_equal(log.wrench, ws.values)
    roles = inspect_file(path)["roles"]
    assert (roles["joint_topic"], roles["wrench_topic"], roles["problem"]) == (JOINTS, WRENCH, None)
    if encoding == "cdr":
        assert roles["wrench_frame_id"] == "ft_link"


def _raw_bag(path, js, joint_topics, log_time=lambda ns: ns):
    """JointState topics (name -> q scale) and a WrenchStamped topic, written message by
    message with the mcap library; ``log_time(header_stamp_ns)`` is the recording time."""
    from mcap.writer import Writer

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped
    from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS, WRENCH_STAMPED

    stamps = np.round(js.t * 1e9).astype(np.int64) + 1_000_000_000
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        sj = w.register_schema(JOINT_STATE, "ros2msg", MSGDEFS[JOINT_STATE].encode())
        sw = w.register_schema(WRENCH_STAMPED, "ros2msg", MSGDEFS[WRENCH_STAMPED].encode())
        payloads = {w.register_channel(name, "cdr", sj):
                    encode_joint_states(stamps, js.names, scale * js.q, js.dq, js.tau)
                    for name, scale in joint_topics.items()}  # fmt: skip
        payloads[w.register_channel(WRENCH, "cdr", sw)] = encode_wrench_stamped(
            stamps, np.ones((stamps.size, 6))
        )
        for i, ns in enumerate(stamps.tolist()):
            for channel, messages in payloads.items():
                w.add_message(channel, int(log_time(ns)), messages[i], ns)
        w.finish()


def test_several_topics_of_a_type_are_listed_and_one_is_chosen_by_name(tmp_path):
    path = tmp_path / "two.mcap"
    js = joint_stream(n=30)
    _raw_bag(path, js, {"/joint_states": 1.0, "/joint_commands": 2.0})
    with pytest.raises(LogError, match=r"several sensor_msgs/msg/JointState topics.*--joint-topic"):
        read_log(path)
    assert "several" in inspect_file(path)["roles"]["problem"]
    log = LogMapping.parse(joint_topic="/joint_commands").read(path)
    np.testing.assert_array_equal(log.q, 2 * js.q)
    assert log.metadata["wrench_topic"] == WRENCH  # the other role still picked by type


def test_a_bag_without_wrench_topic_is_joint_data_and_a_named_one_must_exist(tmp_path):
    path = tmp_path / "joints.mcap"
    js = joint_stream(n=25)
    write_mcap_streams(path, js, None, joint_topic=JOINTS)
    log = read_log(path)
    assert not log.has_wrench and log.metadata["wrench_topic"] is None
    np.testing.assert_array_equal(log.tau, js.tau)
    assert inspect_file(path)["roles"]["note"].startswith("no wrench topic: joint data only")
    with pytest.raises(LogError, match=r"no topic '/wrench'"):
        read_log(path, wrench_topic="/wrench")
    empty = tmp_path / "nothing.mcap"
    write_mcap_streams(empty, js, WrenchStream(js.t, np.ones((25, 1)), ("fx",), "t"),
                       joint_topic="/other", wrench_topic=WRENCH)  # fmt: skip
    with pytest.raises(LogError, match="topic '/joint_states'"):
        read_log(empty, joint_topic="/joint_states")


def test_time_source_log_takes_the_recording_time(tmp_path):
    path = tmp_path / "stamps.mcap"
    js = joint_stream(n=30)
    base = 1_000_000_000
    _raw_bag(path, js, {JOINTS: 1.0}, log_time=lambda ns: base + 2 * (ns - base))
    header = read_log(path)
    logged = LogMapping.parse(time_source="log").read(path)
    assert logged.metadata["time_source"] == "log"
    np.testing.assert_allclose(header.t, js.t, atol=1e-9)
    np.testing.assert_allclose(logged.t, 2 * js.t, atol=1e-9)  # recorded at twice the stamps


def test_cli_inspect_shows_the_roles_of_the_topics(tmp_path):
    path = tmp_path / "franka.mcap"
    _bag(path, joint_topic=JOINTS, wrench_topic=WRENCH)
    result = CliRunner().invoke(app, ["inspect", str(path)])
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    assert f"roles: joints {JOINTS}, wrench {WRENCH}" in text and "'ft_link'" in text
    result = CliRunner().invoke(app, ["inspect", str(path), "--wrench-topic", "/nope", "--json"])
    assert json.loads(result.output)["roles"]["problem"].startswith("no topic '/nope'")
