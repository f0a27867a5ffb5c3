"""Fuzzing: damaged MCAP and CSV files give a LogError (or a Log, with at most a LogWarning),
never another exception."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ident.errors import LogError
from ident.ingest import Log, LogWarning, WrenchStream, align, inspect_file, read_log, write_log
from ident.ingest import write_mcap_streams as _write_streams
from tests.ingest.ingest_helpers import joint_stream, linear_wrench

FUZZ = settings(
    max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _mcap_streams():
    js = joint_stream(n=60)
    ws, a, b = linear_wrench(n=30, rate=500.0)
    return js, ws, a, b


@functools.cache
def _mcap_bytes(variant: str) -> bytes:
    import tempfile
    from pathlib import Path

    js, ws, _, _ = _mcap_streams()
    options = {
        "zstd": dict(compression="zstd"),
        "plain": dict(compression="none", crc=False, chunk_size=2048),
        "json": dict(compression="lz4", encoding="json", chunk_size=4096),
    }[variant]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "f.mcap"
        _write_streams(path, js, ws, **options)
        return path.read_bytes()


def _csv_log() -> Log:
    js = joint_stream(n=20)
    return align(js, WrenchStream(js.t, np.ones((20, 3)), ("fx", "fy", "tz"), "t"))


@functools.cache
def _csv_bytes() -> bytes:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "f.csv"
        write_log(_csv_log(), path)
        return path.read_bytes()


def _only_log_errors(path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # anything but a LogWarning would fail the test
        warnings.simplefilter("ignore", LogWarning)
        for call in (read_log, inspect_file):
            try:
                out = call(path)
            except LogError:
                continue
            assert isinstance(out, Log | dict)


def _assert_same_log(log: Log, expected: Log) -> None:
    assert log.joint_names == expected.joint_names and log.axes == expected.axes
    assert log.segments == expected.segments
    for name in ("t", "q", "dq", "ddq", "tau", "wrench"):
        got, want = getattr(log, name), getattr(expected, name)
        assert (got is None) == (want is None), name
        if want is not None:
            np.testing.assert_array_equal(got, want, err_msg=name)


@pytest.mark.parametrize("variant", ["zstd", "plain", "json"])
def test_the_unmodified_mcap_reads_into_the_expected_log(tmp_path, variant):
    """Positive control: the file the fuzzers damage reads, undamaged, into the exact Log."""
    js, ws, a, b = _mcap_streams()
    path = tmp_path / "f.mcap"
    path.write_bytes(_mcap_bytes(variant))
    log = read_log(path)
    n = 59  # the joint samples inside the wrench's time span (its last stamp is 0.058 s)
    assert log.n_samples == n and log.joint_names == js.names and log.axes == ws.axes
    for name in ("t", "q", "dq", "tau"):
        np.testing.assert_array_equal(getattr(log, name), getattr(js, name)[:n], err_msg=name)
    assert log.ddq is None
    np.testing.assert_allclose(log.wrench, a + b * log.t[:, None], rtol=0, atol=1e-12)
    _assert_same_log(log, align(js, ws))
    summary = inspect_file(path)
    assert summary["joint_topics"] == ["/joint_states"] and summary["wrench_topics"] == [
        "/base_wrench"
    ]


def test_the_unmodified_csv_reads_into_the_expected_log(tmp_path):
    """Positive control: the CSV the fuzzer damages reads, undamaged, into the Log it holds."""
    path = tmp_path / "f.csv"
    path.write_bytes(_csv_bytes())
    assert _csv_bytes().startswith(b"t,")
    _assert_same_log(read_log(path), _csv_log())
    assert inspect_file(path)["rows"] == 20


@FUZZ
@given(variant=st.sampled_from(["zstd", "plain", "json"]), data=st.data())
def test_truncated_mcap(tmp_path_factory, variant, data):
    raw = _mcap_bytes(variant)
    cut = data.draw(st.integers(0, len(raw) - 1))
    path = tmp_path_factory.mktemp("cut") / "cut.mcap"
    path.write_bytes(raw[:cut])
    _only_log_errors(path)


@FUZZ
@given(variant=st.sampled_from(["zstd", "plain", "json"]), data=st.data())
def test_flipped_bytes_mcap(tmp_path_factory, variant, data):
    raw = bytearray(_mcap_bytes(variant))
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] = data.draw(st.integers(0, 255))
    path = tmp_path_factory.mktemp("flip") / "flip.mcap"
    path.write_bytes(bytes(raw))
    _only_log_errors(path)


@FUZZ
@given(data=st.data())
def test_damaged_csv(tmp_path_factory, data):
    raw = bytearray(_csv_bytes())
    action = data.draw(st.sampled_from(["cut", "flip", "insert"]))
    if action == "cut":
        raw = raw[: data.draw(st.integers(0, len(raw) - 1))]
    else:
        for _ in range(data.draw(st.integers(1, 6))):
            i = data.draw(st.integers(0, len(raw) - 1))
            byte = data.draw(st.sampled_from(list(b',\n\r.-+eE0123456789 "nax\x00\xff')))
            if action == "flip":
                raw[i] = byte
            else:
                raw.insert(i, byte)
    path = tmp_path_factory.mktemp("csv") / "damaged.csv"
    path.write_bytes(bytes(raw))
    _only_log_errors(path)


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    header=st.lists(
        st.sampled_from(
            ["t", "time", "q1", "q2", "dq1", "dq2", "q_a", "dq_a", "fx", "tz", "x", "tau1", "ddq1"]
        ),
        min_size=1,
        max_size=8,
    ),
    cells=st.lists(
        st.one_of(
            st.floats(width=64).map(repr),
            st.just(""),
            st.just("nan"),
            st.text("0123456789.-e", max_size=6),
        ),
        max_size=40,
    ),
)
def test_random_csv_tables(tmp_path_factory, header, cells):
    n = len(header)
    rows = [",".join(cells[i : i + n]) for i in range(0, len(cells), n)]
    path = tmp_path_factory.mktemp("tab") / "tab.csv"
    path.write_text(",".join(header) + "\n" + "\n".join(rows) + "\n")
    _only_log_errors(path)


@pytest.mark.parametrize(
    "junk",
    [
        b"",
        b"\x89MCAP0\r\n",
        b"\x89MCAP0\r\n" + b"\x06" + b"\xff" * 8,
        b"\x89MCAP0\r\n\x01\x05\x00\x00\x00\x00\x00\x00\x00abc",
    ],
)
def test_handmade_broken_mcap(tmp_path, junk):
    path = tmp_path / "junk.mcap"
    path.write_bytes(junk)
    _only_log_errors(path)


@pytest.mark.parametrize("origin", ["99999999999999999999999", "-5", "abc", ""])
def test_bad_time_origin_metadata_falls_back_to_the_first_stamp(tmp_path, origin):
    from mcap.writer import Writer

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped
    from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS, WRENCH_STAMPED

    js = joint_stream(n=20)
    stamps = 1_700_000_000_000_000_000 + np.arange(20) * 1_000_000
    path = tmp_path / "origin.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2")
        w.add_metadata("ident", {"time_origin_ns": origin})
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
        jp = encode_joint_states(stamps, js.names, js.q, js.dq, None)
        wp = encode_wrench_stamped(stamps, np.ones((20, 6)))
        for i in range(20):
            w.add_message(cj, int(stamps[i]), jp[i], int(stamps[i]))
            w.add_message(cw, int(stamps[i]), wp[i], int(stamps[i]))
        w.finish()
    log = read_log(path)
    assert log.t[0] == 0.0 and log.metadata["time_origin_ns"] == int(stamps[0])
