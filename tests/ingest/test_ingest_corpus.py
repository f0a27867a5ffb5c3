"""The real rosbag2 bags of tests/data/rosbag2-mcap: a clear LogError listing the topics, and a
summary."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.errors import LogError
from ident.ingest import inspect_file, read_log
from tests.conftest import DATA

CORPUS = DATA / "rosbag2-mcap"


def _bags() -> list[str]:
    """The corpus bags' names, at collection time."""
    return [p.name for p in sorted(CORPUS.glob("*.mcap"))]


def _reference_channels(path):
    """Topics, types and message counts according to the mcap library (independent reader)."""
    from mcap.reader import make_reader

    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        for channel in summary.channels.values():
            counts.setdefault(channel.topic, 0)
            types[channel.topic] = summary.schemas[channel.schema_id].name
        for _, channel, _ in reader.iter_messages(log_time_order=False):
            counts[channel.topic] += 1
    return counts, types


@pytest.fixture(params=_bags() or ["missing"])
def bag(request):
    path = CORPUS / request.param
    if not path.is_file():
        pytest.fail(f"{CORPUS}: no .mcap bags in the corpus folder")
    return path


def test_the_corpus_is_there():
    assert len(_bags()) >= 8, f"{CORPUS}: expected at least 8 rosbag2 bags, found {_bags()}"


def test_read_gives_log_error_listing_topics(bag):
    counts, types = _reference_channels(bag)
    with pytest.raises(LogError) as info:
        read_log(bag)
    text = str(info.value)
    assert str(bag) in text
    assert "/joint_states" in text
    for topic, type_name in types.items():
        assert topic in text and type_name in text
        assert f"{counts[topic]} messages" in text


def test_asking_for_an_existing_topic_of_another_type_says_so(bag):
    _, types = _reference_channels(bag)
    topic = next(iter(types))
    with pytest.raises(LogError, match="expected sensor_msgs/msg/JointState in cdr or json"):
        read_log(bag, joint_topic=topic)


def test_inspect_matches_the_mcap_library(bag):
    counts, types = _reference_channels(bag)
    summary = inspect_file(bag)
    json.dumps(summary)  # serializable
    assert summary["format"] == "mcap" and summary["profile"] == "ros2"
    by_topic = {}
    for t in summary["topics"]:
        by_topic[t["topic"]] = by_topic.get(t["topic"], 0) + t["count"]
        assert t["type"] == types[t["topic"]]
        assert t["role"] is None
    assert by_topic == counts
    assert summary["messages"] == sum(counts.values())
    assert summary["joint_topics"] == [] and summary["wrench_topics"] == []


def test_cli_inspect_summarizes_without_traceback(bag):
    runner = CliRunner()
    result = runner.invoke(app, ["inspect", str(bag)])
    assert result.exit_code == 0, result.output
    assert "not readable as a log" in result.output
    result = runner.invoke(app, ["inspect", str(bag), "--json"])
    assert result.exit_code == 0
    assert json.loads(result.output)["path"] == str(bag)


def test_wrong_encoding_bag_is_named():
    bag = CORPUS / "wrong_rmw_test_0.mcap"
    with pytest.raises(LogError, match="message encoding 'wrong_format'"):
        read_log(bag, joint_topic="/test_topic")
    summary = inspect_file(bag)
    assert {t["message_encoding"] for t in summary["topics"]} == {"wrong_format"}


def test_cli_inspect_of_a_bad_file_is_a_message(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    result = CliRunner().invoke(app, ["inspect", str(bad)])
    assert result.exit_code == 1
    assert "not a readable MCAP file" in result.output
    assert "Traceback" not in result.output
