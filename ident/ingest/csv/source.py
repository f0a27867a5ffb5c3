"""Opening a CSV log within its limits: a regular file, its header line read and checked
before the rest, the column names split and counted.

Whatever parses the numbers (:class:`~ident.ingest.csv.table.CsvTable` today) starts from
:func:`open_csv`, so the limits hold for any parser: the file is a regular file of at most
``max_csv_bytes``, its first line is found within the first ``max_line_bytes`` (the rest of
the file is not read when it is not), it has at most ``max_columns`` names, and messages quote
at most ~100 characters of it.
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass

from ident.errors import LogError
from ident.ingest.files import quote, quote_list, regular_file
from ident.limits import ReadLimits, limits_or_default


@dataclass(frozen=True, eq=False)
class CsvSource:
    """A CSV file's bytes and its header.

    Attributes
    ----------
    path : str
        The path as given (for messages).
    data : bytes
        The whole file.
    columns : list of str
        The header's names, split like the parser splits fields.
    body : int
        Offset of the first byte after the header line.
    limits : ReadLimits
    """

    path: str
    data: bytes
    columns: list[str]
    body: int
    limits: ReadLimits


def split_fields(line: str) -> list[str]:
    """The fields of one CSV line, split at commas outside double quotes (as the parser does),
    stripped of blanks and of their quotes."""
    fields, current, quoted = [], [], False
    for ch in line.rstrip("\r\n"):
        if ch == '"':
            quoted = not quoted
        elif ch == "," and not quoted:
            fields.append("".join(current))
            current = []
            continue
        current.append(ch)
    fields.append("".join(current))
    out = []
    for field in fields:
        field = field.strip()
        if len(field) >= 2 and field[0] == field[-1] == '"':
            field = field[1:-1].replace('""', '"')
        out.append(field)
    return out


def _header(path: str, head: bytes, limits: ReadLimits) -> tuple[list[str], int]:
    """The column names of the first line of ``head`` and the offset after that line."""
    end = head.find(b"\n")
    if end < 0 and len(head) > limits.max_line_bytes:
        raise LogError(
            f"{path}: the header line is longer than {limits.max_line_bytes} bytes "
            f"(max_line_bytes); it starts {quote(head)}"
        )
    end = len(head) if end < 0 else end
    try:
        line = head[:end].decode("utf-8-sig").strip("\r")
    except UnicodeDecodeError as exc:
        raise LogError(f"{path}: the header line is not UTF-8 text ({exc.reason})") from None
    if not line.strip():
        raise LogError(f"{path}: empty file or empty header line; expected CSV column names")
    columns = split_fields(line)
    if len(columns) > limits.max_columns:
        raise LogError(
            f"{path}: the header has {len(columns)} columns, more than the limit of "
            f"{limits.max_columns} (max_columns); it starts {quote(line)}"
        )
    counts = Counter(c.lower() for c in columns)
    if len(counts) != len(columns):
        dup = sorted({c for c in columns if counts[c.lower()] > 1})
        raise LogError(f"{path}: duplicate column names {quote_list(dup)}")
    return columns, end + 1


def open_csv(
    path: str | os.PathLike, limits: ReadLimits | None = None, *, data: bytes | None = None
) -> CsvSource:
    """Read a CSV log's header, then (if it passes) the whole file.

    Parameters
    ----------
    path : path-like
        A regular file (symlinks followed; devices, FIFOs and directories are refused).
    limits : ReadLimits, optional
        ``max_csv_bytes``, ``max_line_bytes`` and ``max_columns`` (default
        :data:`~ident.limits.DEFAULT_LIMITS`).
    data : bytes, optional
        The file's bytes, fetched already (from a URL): checked the same way, and ``path``
        only names them in messages.

    Raises
    ------
    LogError
        If the file is not a readable regular file, exceeds a limit, or its header is empty,
        not UTF-8, or names a column twice.
    """
    limits = limits_or_default(limits)
    shown = os.fspath(path)
    if data is not None:
        if len(data) > limits.max_csv_bytes:
            raise LogError(
                f"{shown}: the CSV file is {len(data)} bytes, more than the limit of "
                f"{limits.max_csv_bytes} (max_csv_bytes)"
            )
        columns, body = _header(shown, data[: limits.max_line_bytes + 1], limits)
        return CsvSource(shown, data, columns, body, limits)
    resolved, size = regular_file(path, "CSV file")
    if size > limits.max_csv_bytes:
        raise LogError(
            f"{shown}: the CSV file is {size} bytes, more than the limit of "
            f"{limits.max_csv_bytes} (max_csv_bytes)"
        )
    try:
        with open(resolved, "rb") as fh:
            head = fh.read(limits.max_line_bytes + 1)
            columns, body = _header(shown, head, limits)
            fh.seek(0)
            data = fh.read(limits.max_csv_bytes + 1)
    except OSError as exc:
        raise LogError(f"{shown}: cannot read ({exc.strerror or exc})") from None
    if len(data) > limits.max_csv_bytes:
        raise LogError(f"{shown}: the CSV file grew past {limits.max_csv_bytes} bytes")
    return CsvSource(shown, data, columns, body, limits)
