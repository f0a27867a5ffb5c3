"""CSV logs under ReadLimits: regular files only, the header line and the column count checked
before the rest is read, error messages that quote at most ~100 characters, and line lookups
with flat memory; with positive controls at each limit."""

from __future__ import annotations

import os

import numpy as np
import pytest

from ident.errors import LogError
from ident.ingest import inspect_file, read_log
from ident.ingest.csv.table import CsvTable
from ident.limits import MiB, ReadLimits
from ident.robot import datasets_dir
from tests.ingest import bombs

WIDE = datasets_dir() / "logs" / "planar3_excitation.csv"
MESSAGE_CHARS = 400  # a message with its path and a ~100 character quote


def message_of(call, *args, **kwargs) -> str:
    with pytest.raises(LogError) as info:
        call(*args, **kwargs)
    return str(info.value)


def test_a_header_longer_than_max_line_bytes_is_refused_after_reading_that_much(tmp_path):
    path = tmp_path / "long.csv"
    path.write_bytes(b"t," + b"c" * (3 * MiB) + b"\n0,1\n")
    text = message_of(read_log, path)
    assert "longer than 1048576 bytes (max_line_bytes)" in text
    assert len(text) < MESSAGE_CHARS
    assert len(message_of(inspect_file, path)) < MESSAGE_CHARS
    # positive control: a header of exactly the limit is read
    limit = len(b"t,q1,dq1,fx")
    good = tmp_path / "good.csv"
    good.write_text("t,q1,dq1,fx\n0,0,0,1\n0.001,0,0,1\n")
    assert inspect_file(good, limits=ReadLimits(max_line_bytes=limit))["rows"] == 2
    assert "max_line_bytes" in message_of(
        inspect_file, good, limits=ReadLimits(max_line_bytes=limit - 1)
    )


def test_more_columns_than_max_columns_are_refused_with_a_short_message(tmp_path):
    path = tmp_path / "wide.csv"
    names = [f"column_with_a_long_name_{i}" for i in range(5000)]
    path.write_text(",".join(["t", *names]) + "\n" + ",".join(["0"] * 5001) + "\n")
    text = message_of(read_log, path)
    assert "5001 columns, more than the limit of 4096 (max_columns)" in text
    assert len(text) < MESSAGE_CHARS
    assert inspect_file(path, limits=ReadLimits(max_columns=5001))["columns"][:2] == [
        "t",
        "column_with_a_long_name_0",
    ]


LONG = ",".join(f"x{i}" * 30 for i in range(3000))  # 3000 columns of ~100 characters


@pytest.mark.parametrize(
    "header, body, column_map, expected",
    [
        (",".join(["dup"] * 3000), "", None, "duplicate column names ['dup']"),
        ("t,q1,dq1,fx," + LONG, "", None, "no data rows below the header ['t', 'q1'"),
        ("t,q1,dq1,fx," + LONG, "1,2\n", None, "fewer fields than the 3004 columns"),
        ("t,q1,dq1,fx", "0,0,0," + "z" * (5 * MiB) + "\n", None, "found 'zzzz"),
        ("q1,dq1,fx," + LONG, "0,0,0\n", None, "no time column"),
        ("t,fx," + LONG, "0,0\n", None, "no joint position columns"),
    ],
)
def test_error_messages_quote_at_most_about_100_characters(
    tmp_path, header, body, column_map, expected
):
    path = tmp_path / "bad.csv"
    path.write_text(header + "\n" + body)
    text = message_of(read_log, path, column_map=column_map)
    assert expected in text
    assert len(text) < MESSAGE_CHARS


def test_max_csv_bytes_is_checked_before_reading(tmp_path):
    size = WIDE.stat().st_size
    assert "max_csv_bytes" in message_of(read_log, WIDE, limits=ReadLimits(max_csv_bytes=size - 1))
    assert read_log(WIDE, limits=ReadLimits(max_csv_bytes=size)).n_samples > 1000  # control


def test_non_regular_files_are_refused_without_reading(tmp_path):
    zero = tmp_path / "zero.csv"
    zero.symlink_to("/dev/zero")
    assert "not a regular file (a device, FIFO or socket behind a symlink)" in message_of(
        read_log, zero
    )
    assert "not a regular file" in message_of(inspect_file, zero)
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)  # opening it would block: it is never opened
    assert "not a regular file" in message_of(read_log, fifo)
    folder = tmp_path / "folder.csv"
    folder.mkdir()
    assert "is a directory" in message_of(read_log, folder)
    link = tmp_path / "link.csv"
    link.symlink_to(WIDE)  # positive control: a symlink to a regular file is followed
    assert read_log(link).n_samples == read_log(WIDE).n_samples


def reference_line_of(data: bytes, header_line: int, row: int) -> int:
    """The naive line lookup (every line held; blank lines are not data rows)."""
    line, seen = header_line, -1
    for raw in data.split(b"\n")[header_line:]:
        line += 1
        if raw.strip():
            seen += 1
            if seen == row:
                return line
    return line


@pytest.mark.parametrize("seed", range(6))
def test_line_of_matches_the_naive_lookup_across_pieces(tmp_path, seed):
    """Blank and whitespace lines, CRLF, a missing final newline, lines across 1 MiB pieces."""
    rng = np.random.default_rng(seed)
    lines = []
    for _ in range(int(rng.integers(1000, 60_000))):
        kind = rng.integers(0, 6)
        lines.append(
            ["", " \t", "\r", "1,2", "3," + "4" * int(rng.integers(1, 300)), "5,6\r"][kind]
        )
    text = "a,b\n" + "\n".join(lines) + ("\n" if seed % 2 else "")
    path = tmp_path / "lines.csv"
    path.write_text(text)
    table = CsvTable(path)
    data = text.encode()
    rows = sum(1 for line in lines if line.strip())
    for row in [0, 1, rows // 3, rows // 2, rows - 1, rows, rows + 5, *rng.integers(0, rows, 20)]:
        expected = reference_line_of(data, table.dialect.header_line, int(row))
        assert table.line_of(int(row)) == expected, row


@pytest.mark.slow
def test_the_190_MB_header_line_through_the_cli(tmp_path):
    """Before: 59 s, 2.3 GB and a 199 MB message (``ident inspect``: over 600 s, 6.4 GB)."""
    path = tmp_path / "header.csv"
    with open(path, "wb") as fh:
        fh.write(b"t")
        block = b",column" * (1 << 20)
        for _ in range(190 * MiB // len(block)):
            fh.write(block)
        fh.write(b"\n0,1\n")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    idle = bombs.cli_measured("inspect", str(empty)).peak_rss_mb
    for command in (["inspect", str(path)], ["identify", str(path), "--robot", "planar3"]):
        if command[0] == "identify":
            command += ["--out", str(tmp_path / "e.json")]
        run = bombs.cli_measured(*command)
        print(
            f"\n{command[0]} 190 MB header: exit {run.returncode}, {run.seconds:.1f} s, "
            f"peak {run.peak_rss_mb:.0f} MB (inspect idle {idle:.0f} MB), "
            f"stderr {len(run.stderr)} bytes"
        )
        assert run.returncode == 1 and len(bombs.error_lines(run.stderr)) == 1, run.stderr
        assert "max_line_bytes" in run.stderr and len(run.stderr) < 1000
        assert run.seconds < 30  # measured 3-10 s, mostly imports
        assert run.peak_rss_mb - idle < 500  # identify imports ~100 MB more than inspect


@pytest.mark.slow
def test_a_symlink_to_dev_zero_through_the_cli(tmp_path):
    """Before: read without limit (killed after 20 s, still reading)."""
    for name in ("zero.csv", "zero.mcap"):
        link = tmp_path / name
        link.symlink_to("/dev/zero")
        for command in (["inspect", str(link)], ["identify", str(link), "--robot", "planar3"]):
            if command[0] == "identify":
                command += ["--out", str(tmp_path / "e.json")]
            run = bombs.cli_measured(*command, timeout=60)
            assert not run.timed_out
            assert run.returncode == 1 and len(bombs.error_lines(run.stderr)) == 1, run.stderr
            assert "not a regular file" in run.stderr
