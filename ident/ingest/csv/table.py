"""The raw side of CSV logs: the header, line-aligned pieces, and the parsed number columns.

:class:`CsvTable` reads a file once, splits its header like the parser splits fields, and
parses chosen columns into floats with the numba kernel of :mod:`ident.ingest.csv.parse` (on
several threads for big files). Errors name the file, the line and the column.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.ingest.csv.parse import (
    _EXACT_POW10,
    PARSE_FIELDS,
    PARSE_NUMBER,
    PARSE_OK,
    PARSE_SLOW_OVERFLOW,
    POW10_HI,
    POW10_LO,
    parse_body,
)

_PIECE_BYTES = 8 << 20


def _pieces(data: bytes, start: int) -> list[tuple[int, int]]:
    """``[start, end)`` byte ranges of whole lines, one per thread for big files."""
    workers = min(os.cpu_count() or 1, 4)
    size = len(data) - start
    if workers == 1 or size < 2 * _PIECE_BYTES:
        return [(start, len(data))]
    cuts = [start]
    for i in range(1, workers):
        j = data.find(b"\n", start + i * size // workers)
        if j < 0 or j + 1 <= cuts[-1]:
            break
        cuts.append(j + 1)
    cuts.append(len(data))
    return [(a, b) for a, b in itertools.pairwise(cuts) if b > a]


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


class CsvTable:
    """The header and raw bytes of a CSV file (read from ``path``, or ``data`` when given)."""

    def __init__(self, path: str | os.PathLike, data: bytes | None = None) -> None:
        self.path = os.fspath(path)
        try:
            self.data = data if data is not None else Path(path).read_bytes()
        except OSError as exc:
            raise LogError(f"{self.path}: cannot read ({exc.strerror or exc})") from None
        end = self.data.find(b"\n")
        end = len(self.data) if end < 0 else end
        try:
            line = self.data[:end].decode("utf-8-sig").strip("\r")
        except UnicodeDecodeError as exc:
            raise LogError(f"{self.path}: the header line is not UTF-8 text ({exc})") from None
        if not line.strip():
            raise LogError(
                f"{self.path}: empty file or empty header line; expected CSV column names"
            )
        self.columns = split_fields(line)
        self.body = end + 1
        lower = [c.lower() for c in self.columns]
        if len(set(lower)) != len(lower):
            dup = sorted({c for c in self.columns if lower.count(c.lower()) > 1})
            raise LogError(f"{self.path}: duplicate column names {dup}")
        self.index = {c.lower(): i for i, c in enumerate(self.columns)}

    def find(self, name: str) -> int | None:
        return self.index.get(name.lower())

    def first_row(self) -> list[str]:
        rest = self.data[self.body :].decode("utf-8", errors="replace")
        for line in rest.split("\n"):
            if line.strip():
                return split_fields(line)
        return []

    def line_of(self, row: int) -> int:
        """1-based file line of data row ``row`` (blank lines are skipped by the parser)."""
        line, seen = 1, -1
        for raw in self.data[self.body :].split(b"\n"):
            line += 1
            if raw.strip():
                seen += 1
                if seen == row:
                    return line
        return line

    def parse(self, wanted: list[int]) -> NDArray[np.float64]:
        """The columns ``wanted`` (file indices) as floats, shape (rows, len(wanted)).

        Big files are cut at line ends into pieces parsed on several threads (the kernel
        releases the GIL); every piece writes its own rows of one output array.
        """
        use = np.full(len(self.columns), -1, np.int64)
        for k, c in enumerate(wanted):
            use[c] = k
        buf = np.frombuffer(self.data, np.uint8)
        pieces = _pieces(self.data, self.body)
        # rows of piece i start at the number of line ends before it (blank lines compacted after)
        per_piece = [self.data.count(b"\n", a, b) for a, b in pieces]  # one pass over the file
        first_rows = [sum(per_piece[:i]) for i in range(len(pieces))]
        rows_max = sum(per_piece) + 1
        out = np.empty((rows_max, len(wanted)))

        def run(i: int):
            a, b = pieces[i]
            capacity = min(rows_max * len(wanted), 1 << 16)
            while True:
                slow = np.empty((capacity, 4), np.int64)
                result = parse_body(
                    buf[:b],
                    a,
                    len(self.columns),
                    use,
                    out[first_rows[i] :],
                    slow,
                    POW10_HI,
                    POW10_LO,
                    _EXACT_POW10,
                )
                if result[2] != PARSE_SLOW_OVERFLOW:
                    return (*result, slow)
                capacity = rows_max * len(wanted)

        if len(pieces) == 1:
            results = [run(0)]
        else:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(len(pieces)) as pool:
                results = list(pool.map(run, range(len(pieces))))
        rows, slow_parts = 0, []
        for i, (n_rows, extra, code, slow) in enumerate(results):
            if code != PARSE_OK:
                rows, extra = rows + n_rows, extra
                break
            if rows != first_rows[i]:  # blank lines before: close the hole
                out[rows : rows + n_rows] = out[first_rows[i] : first_rows[i] + n_rows]
            slow = slow[:extra].copy()
            slow[:, 0] += rows
            slow_parts.append(slow)
            rows += n_rows
        else:
            code, extra = PARSE_OK, 0
        slow = np.concatenate(slow_parts) if slow_parts else np.zeros((0, 4), np.int64)
        if code == PARSE_FIELDS:
            raise LogError(
                f"{self.path}: line {self.line_of(rows)} has "
                f"{'more' if extra >= len(self.columns) else 'fewer'} "
                f"fields than the {len(self.columns)} columns of the header {self.columns}"
            )
        if code == PARSE_NUMBER:
            text = self._field(rows, extra)
            raise LogError(
                f"{self.path}: line {self.line_of(rows)}, column {self.columns[extra]!r}: "
                f"expected a number, found {text!r}"
            )
        assert code == PARSE_OK
        for r, k, a, b in slow:
            try:
                out[r, k] = float(self.data[a:b].strip().strip(b'"'))
            except ValueError:
                raise LogError(
                    f"{self.path}: line {self.line_of(int(r))}, "
                    f"column {self.columns[wanted[k]]!r}: "
                    f"expected a number, found {self.data[a:b]!r}"
                ) from None
        if rows == 0:
            raise LogError(f"{self.path}: no data rows below the header {self.columns}")
        return out[:rows]

    def _field(self, row: int, col: int) -> str:
        line = self.line_of(row)
        raw = self.data.split(b"\n", line)[line - 1] if line >= 1 else b""
        fields = split_fields(raw.decode("utf-8", errors="replace"))
        return fields[col] if col < len(fields) else raw.decode("utf-8", errors="replace")
