"""CSV: round trips, layouts, column maps, dialects, exact number parsing and clear errors."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ident.errors import LogError
from ident.ingest import (
    WrenchStream,
    align,
    inspect_file,
    read_csv_pair,
    read_log,
    write_csv_pair,
    write_log,
)
from ident.ingest.csv.table import CsvTable
from ident.robot import planar3
from tests.ingest.ingest_helpers import joint_stream, linear_wrench


def _log(n=300, with_ddq=True):
    js = joint_stream(n=n)
    ddq = -js.q if with_ddq else None
    js = type(js)(js.t + 12.5, js.q, js.dq, ddq, js.tau, js.names, "t")
    ws = WrenchStream(
        js.t, np.random.default_rng(2).normal(size=(n, 3)) * 1e3, ("fx", "fy", "tz"), "t"
    )
    return align(js, ws)


def test_wide_round_trip_is_exact(tmp_path):
    log = _log()
    path = tmp_path / "wide.csv"
    write_log(log, path)
    back = read_log(path)
    assert back.equals(log)
    assert back.ddq is not None and back.tau is not None
    header = path.read_text().splitlines()[0].split(",")
    assert header[:2] == ["t", "q_joint1"] and header[-3:] == ["fx", "fy", "tz"]


def test_pair_round_trip_and_multi_rate(tmp_path):
    js = joint_stream(n=1000)
    ws, a, b = linear_wrench(n=300, rate=300.0)
    jp, wp = tmp_path / "joints.csv", tmp_path / "wrench.csv"
    write_csv_pair(None, jp, wp, joints=js, wrench=ws)
    log = read_log((jp, wp))
    inside = js.t <= ws.t[-1] + 1e-12
    np.testing.assert_array_equal(log.q, js.q[inside])
    np.testing.assert_allclose(log.wrench, a + b * log.t[:, None], atol=1e-12, rtol=0)
    assert log.metadata["layout"] == "pair"
    # the two-file writer from a log gives the log back
    log2 = _log()
    write_csv_pair(log2, jp, wp)
    assert read_csv_pair(jp, wp).equals(log2)


def test_numbered_columns_take_the_robot_names(tmp_path):
    path = tmp_path / "numbered.csv"
    rows = ["t,q1,q2,q3,dq1,dq2,dq3,fx,fy,tz,comment"]
    for i in range(5):
        rows.append(f"{i * 0.01},{i},{2 * i},{3 * i},1,2,3,0.5,0.25,-1,some text")
    path.write_text("\n".join(rows) + "\n")
    log = read_log(path, robot=planar3())
    assert log.joint_names == ("joint1", "joint2", "joint3")
    np.testing.assert_array_equal(log.q[:, 2], 3 * np.arange(5.0))
    assert read_log(path).joint_names == ("joint1", "joint2", "joint3")


def test_named_columns_are_matched_by_name(tmp_path):
    path = tmp_path / "named.csv"
    rows = ["time,q_joint3,q_joint1,q_joint2,dq_joint3,dq_joint1,dq_joint2,tz,fx,fy"]
    for i in range(4):
        rows.append(f"{i},{30 + i},{10 + i},{20 + i},3,1,2,9,7,8")
    path.write_text("\r\n".join(rows) + "\r\n")
    log = read_log(path, robot=planar3())
    np.testing.assert_array_equal(log.q[0], [10, 20, 30])
    np.testing.assert_array_equal(log.dq[0], [1, 2, 3])
    assert log.axes == ("fx", "fy", "tz")
    np.testing.assert_array_equal(log.wrench[0], [7, 8, 9])


def test_column_map_templates_ur_rtde(tmp_path):
    path = tmp_path / "rtde.csv"
    cols = (
        ["timestamp"] + [f"actual_q_{i}" for i in range(3)] + [f"actual_qd_{i}" for i in range(3)]
    )
    cols += ["fx", "fy", "tz"]
    path.write_text(
        ",".join(cols)
        + "\n"
        + "\n".join(
            ",".join(str(v) for v in [i * 0.002, *([0.1 * i] * 3), *([1.0] * 3), 1, 2, 3])
            for i in range(6)
        )
        + "\n"
    )
    log = read_log(path, column_map="ur_rtde", robot=planar3())
    assert log.n_samples == 6
    np.testing.assert_allclose(log.dt, 0.002)


def test_rostopic_preset_reads_names_and_nanoseconds(tmp_path):
    jp, wp = tmp_path / "js.csv", tmp_path / "w.csv"
    head = "%time,field.header.seq,field.header.stamp,field.header.frame_id,"
    head += "field.name0,field.name1,field.name2,field.position0,field.position1,field.position2,"
    head += "field.velocity0,field.velocity1,field.velocity2"
    lines = [head]
    for i in range(10):
        lines.append(
            f"{1_000_000_000 + i * 1_000_000},{i},0,base,joint2,joint3,joint1,"
            f"{2.0},{3.0},{1.0 + i},0.2,0.3,0.1"
        )
    jp.write_text("\n".join(lines) + "\n")
    wl = [
        "%time,field.header.frame_id,field.wrench.force.x,field.wrench.force.y,"
        "field.wrench.force.z,field.wrench.torque.x,field.wrench.torque.y,field.wrench.torque.z"
    ]
    for i in range(10):
        wl.append(f"{1_000_000_000 + i * 1_000_000},ft,{i},0,0,0,0,{-i}")
    wp.write_text("\n".join(wl) + "\n")
    log = read_log((jp, wp), column_map="rostopic", robot=planar3())
    np.testing.assert_array_equal(log.q[:, 0], 1.0 + np.arange(10))
    np.testing.assert_array_equal(log.dq[0], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(log.t - log.t[0], np.arange(10) * 1e-3, atol=1e-9)
    np.testing.assert_array_equal(log.wrench[:, 2], -np.arange(10.0))


def _write_rows(path, header, rows):
    path.write_text(header + "\n" + "\n".join(rows) + "\n")


@pytest.mark.parametrize(
    ("rows", "pattern"),
    [
        (["0,1,1,2", "0.1,x,1,2"], r"line 3, column 'q1': expected a number, found 'x'"),
        (["0,1,1,2", "0.1,1,1"], r"line 3 has fewer fields"),
        (["0,1,1,2", "0.1,1,1,2,5"], r"line 3 has more fields"),
        (["0,1,1,2", "0.1,nan,1,2"], r"line 3, column 'q1': nan; expected finite"),
        (["0,1,1,2", "0.1,,1,2"], r"line 3, column 'q1': expected a number, found ''"),
        (["0,1,1,2", "0,1,1,2"], r"duplicate time stamps"),
        (["0.2,1,1,2", "0.1,1,1,2"], r"decreasing time stamps"),
        ([], r"no data rows"),
    ],
)
def test_bad_rows_name_file_line_and_column(tmp_path, rows, pattern):
    path = tmp_path / "bad.csv"
    _write_rows(path, "t,q1,dq1,fx", rows)
    with pytest.raises(LogError, match=pattern) as info:
        read_log(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("header", "pattern"),
    [
        ("q1,dq1,fx", "no time column"),
        ("t,dq1,fx", "no joint position columns"),
        ("t,q1,fx", "no joint velocity columns"),
        ("t,q1,dq1,fx,FX", "duplicate column names"),
        ("t,q1,q3,dq1,dq3,fx", "numbered joint columns must be q1..q2"),
    ],
)
def test_bad_headers_say_what_was_expected(tmp_path, header, pattern):
    path = tmp_path / "bad.csv"
    n = len(header.split(","))
    _write_rows(path, header, [",".join(["1"] * n)])
    with pytest.raises(LogError, match=pattern):
        read_log(path)


def test_without_wrench_columns_a_wide_file_is_joint_data_and_a_wrench_file_is_refused(tmp_path):
    joints = tmp_path / "joints.csv"
    _write_rows(joints, "t,q1,dq1", ["0,1,1", "0.1,1,1"])
    log = read_log(joints)
    assert log.axes == () and log.wrench.shape == (2, 0)  # a valid log of joint data only
    wrench = tmp_path / "wrench.csv"
    _write_rows(wrench, "t,force", ["0,1", "0.1,1"])
    with pytest.raises(LogError, match="no wrench columns") as info:
        read_log((joints, wrench))
    assert str(wrench) in str(info.value)


def test_other_formats_and_missing_files(tmp_path):
    with pytest.raises(LogError, match="unknown log format"):
        read_log(tmp_path / "x.txt")
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "x.csv")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(LogError, match="empty file"):
        read_log(empty)


def test_gaps_make_segments_and_uniform_resampling(tmp_path):
    log = _log(n=200)
    t = log.t.copy()
    t[100:] += 1.0  # one second missing
    gapped = log.replace(t=t)
    path = tmp_path / "gap.csv"
    write_log(gapped, path)
    back = read_log(path)
    assert back.segments == ((0, 100), (100, 200))
    up = read_log(path, align="uniform", rate=2000.0)
    assert len(up.segments) == 2
    np.testing.assert_allclose(np.diff(up.t[: up.segments[0][1]]), 5e-4)


def test_inspect_csv(tmp_path):
    log = _log(n=50)
    path = tmp_path / "wide.csv"
    write_log(log, path)
    summary = inspect_file(path)
    assert summary["layout"] == "wide"
    assert summary["rows"] == 50
    assert summary["joint_names"] == list(log.joint_names)
    assert summary["axes"] == ["fx", "fy", "tz"]
    assert summary["rate_hz"] == pytest.approx(1000.0)


_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def _parse_one_column(folder, texts):
    path = folder / "col.csv"
    path.write_text("x\n" + "\n".join(texts) + "\n")
    return CsvTable(path).parse([0])[:, 0]


@settings(max_examples=300, deadline=None)
@given(
    st.lists(_finite, min_size=1, max_size=50),
    st.sampled_from(["%r", "%.17g", "%.6e", "%.3f", "%.25g"]),
)
def test_parser_equals_python_float(tmp_path_factory, values, fmt):
    """Correct rounding: every field parses to exactly what float() gives."""
    texts = [(repr(v) if fmt == "%r" else fmt % v) for v in values]
    got = _parse_one_column(tmp_path_factory.mktemp("num"), texts)
    expected = np.array([float(s) for s in texts])
    np.testing.assert_array_equal(got, expected)
    assert np.array_equal(np.signbit(got), np.signbit(expected))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 10**19 - 1), st.integers(-330, 310), st.booleans())
def test_parser_mantissa_exponent_edges(tmp_path_factory, m, e, neg):
    text = f"{'-' if neg else ''}{m}e{e}"
    (got,) = _parse_one_column(tmp_path_factory.mktemp("edge"), [text])
    assert got == float(text) or (np.isinf(float(text)) and np.isinf(got))
    assert np.signbit(got) == np.signbit(float(text))


def test_dispatch_errors(tmp_path):
    log = _log(n=5)
    with pytest.raises(LogError, match="unknown log format"):
        write_log(log, tmp_path / "x.parquet")
    write_log(log, tmp_path / "x.csv")
    with pytest.raises(LogError, match="MCAP files only"):
        read_log(tmp_path / "x.csv", time_source="log")
    with pytest.raises(LogError, match="two streams"):
        read_log(tmp_path / "x.csv", clock_offset=0.1)
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "a_0.mcap").write_bytes(b"")
    (folder / "a_1.mcap").write_bytes(b"")
    with pytest.raises(LogError, match=r"exactly one \.mcap"):
        read_log(folder)


def test_blank_lines_close_up_and_errors_name_the_line(tmp_path):
    log = _log(n=3000)
    path = tmp_path / "big.csv"
    write_log(log, path)
    text = path.read_text().splitlines()
    text.insert(1500, "")  # a blank line inside: rows must close up
    text.insert(10, "   ")
    path.write_text("\n".join(text) + "\n")
    assert read_log(path).equals(log)
    fields = text[2500].split(",")
    for value, message in (("x", "expected a number, found 'x'"), ("inf", "inf; expected finite")):
        fields[1] = value
        text[2500] = ",".join(fields)
        path.write_text("\n".join(text) + "\n")
        with pytest.raises(LogError, match=rf"line 2501, column 'q_joint1': {message}"):
            read_log(path)


def _dialect(text: str, sep: str, decimal: str = ".") -> str:
    """The comma-separated ``text`` written with another separator and decimal mark."""
    lines = []
    for line in text.splitlines():
        fields = line.split(",")
        if decimal != ".":
            fields = [f.replace(".", decimal) for f in fields]
        lines.append(sep.join(fields))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("sep", "decimal", "encoding"),
    [
        (";", ".", "utf-8"),
        (";", ",", "utf-8"),  # spreadsheet export with a decimal comma
        ("\t", ".", "utf-8"),
        ("\t", ",", "utf-16"),  # "Unicode text" spreadsheet export: UTF-16 with a BOM, tabs
        ("  ", ".", "utf-8"),  # blank-aligned table
        (",", ".", "utf-8-sig"),  # UTF-8 with a byte-order mark
        (",", ".", "utf-32"),
    ],
)
def test_separators_decimal_commas_and_encodings(tmp_path, sep, decimal, encoding):
    log = _log(n=40)
    plain = tmp_path / "plain.csv"
    write_log(log, plain)
    path = tmp_path / "other.csv"
    path.write_bytes(_dialect(plain.read_text(), sep, decimal).encode(encoding))
    table = CsvTable(path)
    assert table.dialect.decimal == decimal and table.columns[0] == "t"
    assert read_log(path).equals(log)


def test_comments_quotes_and_line_ends(tmp_path):
    log = _log(n=30)
    plain = tmp_path / "plain.csv"
    write_log(log, plain)
    header, *rows = plain.read_text().splitlines()
    rows[3] = ", ".join(f'"{f}"' for f in rows[3].split(","))  # quoted and padded fields
    rows[7] += "  # a note at the end of a line"
    rows.insert(12, "# a comment line")
    lines = ["# exported by a logger", "# rate 1 kHz", header, *rows]
    path = tmp_path / "commented.csv"
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode())
    assert read_log(path).equals(log)
    saved = tmp_path / "savetxt.csv"  # numpy.savetxt(header=...): the header is a comment
    saved.write_text("\n".join(["# " + header, *plain.read_text().splitlines()[1:]]) + "\n")
    assert read_log(saved).equals(log)


def test_latin1_header_and_text_columns(tmp_path):
    path = tmp_path / "latin.csv"
    rows = ["t,q1,dq1,fx,Temperatur (°C),Bemerkung"]
    rows += [f"{0.01 * i},{i},1,2,21.5,Grüße" for i in range(5)]
    path.write_bytes(("\n".join(rows) + "\n").encode("latin-1"))
    table = CsvTable(path)
    assert table.columns[4] == "Temperatur (°C)"
    log = read_log(path)
    np.testing.assert_array_equal(log.q[:, 0], np.arange(5.0))


def test_integer_columns_huge_integers_and_late_text(tmp_path):
    """pandas types a column of integers as int64: a "-0" keeps its sign; integers beyond 64
    bits are floats like float() makes them; an unread column may turn to text late."""
    path = tmp_path / "ints.csv"
    rows = ["t,q1,dq1,fx,note"]
    for i in range(6):
        q = "-0" if i == 2 else str(i - 3)
        rows.append(f"{i},{q},{10**20 + i},{-(10**19) * i},{'7' if i < 4 else 'late text'}")
    path.write_text("\n".join(rows) + "\n")
    log = read_log(path)
    texts = [r.split(",") for r in rows[1:]]
    for column, got in ((1, log.q[:, 0]), (2, log.dq[:, 0]), (3, log.wrench[:, 0])):
        expected = np.array([float(r[column]) for r in texts])
        np.testing.assert_array_equal(got, expected)
        assert np.array_equal(np.signbit(got), np.signbit(expected))
    assert np.signbit(log.q[2, 0]) and log.q[2, 0] == 0.0
    small = tmp_path / "small_ints.csv"  # int64 columns only: the re-read of the zeros
    small.write_text("t,q1,dq1,fx\n0,3,-0,1\n1,-0,0,2\n2,5,7,-0\n")
    log = read_log(small)
    assert list(np.signbit(log.q[:, 0])) == [False, True, False]
    assert list(np.signbit(log.dq[:, 0])) == [True, False, False]
    assert list(np.signbit(log.wrench[:, 0])) == [False, False, True]


def test_inspect_counts_non_finite_stamps_without_warnings(tmp_path):
    """Found by the CSV fuzz: ``t = inf`` made ``inf - inf`` (a RuntimeWarning) in the summary."""
    path = tmp_path / "inf.csv"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path.write_text("t,q1,dq1,fx\ninf,0,0,1\n")
        one = inspect_file(path)
        path.write_text("t,q1,dq1,fx\n0,0,0,1\ninf,0,0,1\n0.002,0,0,1\n")
        two = inspect_file(path)
    assert one["non_finite_stamps"] == 1 and "duration_s" not in one
    assert two["non_finite_stamps"] == 1 and two["rows"] == 3
    assert two["duration_s"] == 0.002 and two["rate_hz"] == 500.0  # of the finite stamps
