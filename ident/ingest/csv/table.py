"""The raw side of CSV logs: the header, line-aligned pieces, and the parsed number columns.

:class:`CsvTable` reads a file once (through :func:`~ident.ingest.csv.source.open_csv`, which
checks its limits) and parses chosen columns into floats with the numba kernel of
:mod:`ident.ingest.csv.parse` (on several threads for big files). Errors name the file, the
line and the column.
"""

from __future__ import annotations

import itertools
import os
import re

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
from ident.ingest.csv.source import open_csv, split_fields
from ident.ingest.files import quote, quote_list
from ident.limits import ReadLimits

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


_WHITESPACE = np.array([32, 9, 10, 13, 11, 12], np.uint8)  # what bytes.strip() strips
_SCAN_BYTES = 1 << 20
_NON_BLANK = re.compile(rb"[^ \t\n\r\x0b\x0c]")


class CsvTable:
    """The header and raw bytes of a CSV file (opened by :func:`~ident.ingest.csv.source.open_csv`
    within ``limits``; ``data`` are the file's bytes when they were fetched already)."""

    def __init__(
        self,
        path: str | os.PathLike,
        data: bytes | None = None,
        limits: ReadLimits | None = None,
    ) -> None:
        source = open_csv(path, limits, data=data)
        self.path = source.path
        self.data = source.data
        self.columns = source.columns
        self.body = source.body
        self.limits = source.limits
        self.index = {c.lower(): i for i, c in enumerate(self.columns)}

    def find(self, name: str) -> int | None:
        return self.index.get(name.lower())

    def shown_columns(self) -> str:
        """The column names for a message (cut to ~100 characters)."""
        return quote_list(self.columns)

    def first_row(self) -> list[str]:
        """The fields of the first non-blank line below the header (at most
        ``max_line_bytes`` of it)."""
        found = _NON_BLANK.search(self.data, self.body)
        if found is None:
            return []
        start = self.data.rfind(b"\n", self.body, found.start()) + 1 or self.body
        end = self.data.find(b"\n", start, start + self.limits.max_line_bytes)
        end = min(len(self.data), start + self.limits.max_line_bytes) if end < 0 else end
        return split_fields(self.data[start:end].decode("utf-8", errors="replace"))

    def _locate(self, row: int) -> tuple[int, int, int]:
        """1-based file line and byte span of data row ``row`` (blank lines are skipped by
        the parser), scanned in pieces of 1 MiB so memory stays flat in the file size."""
        data, line, seen, pos = self.data, 1, -1, self.body
        while pos < len(data):
            stop = data.find(b"\n", min(len(data), pos + _SCAN_BYTES))
            stop = len(data) if stop < 0 else stop + 1
            piece = np.frombuffer(data, np.uint8, count=stop - pos, offset=pos)
            ends = np.flatnonzero(piece == 10)
            if ends.size == 0 or ends[-1] != piece.size - 1:
                ends = np.append(ends, piece.size)
            starts = np.concatenate(([0], ends[:-1] + 1))
            filled = np.concatenate(([0], np.cumsum(~np.isin(piece, _WHITESPACE), dtype=np.int64)))
            non_blank = np.flatnonzero(filled[ends] > filled[starts])
            if seen + non_blank.size >= row:
                i = int(non_blank[row - seen - 1])
                return line + i + 1, pos + int(starts[i]), pos + int(ends[i])
            seen += non_blank.size
            line += starts.size
            pos = stop
        if pos == self.body or data.endswith(b"\n"):
            line += 1  # the empty line after the last line end
        return line, len(data), len(data)

    def line_of(self, row: int) -> int:
        """1-based file line of data row ``row`` (blank lines are skipped by the parser)."""
        return self._locate(row)[0]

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
                f"fields than the {len(self.columns)} columns of the header "
                f"{self.shown_columns()}"
            )
        if code == PARSE_NUMBER:
            text = self._field(rows, extra)
            raise LogError(
                f"{self.path}: line {self.line_of(rows)}, column {self.columns[extra]!r}: "
                f"expected a number, found {quote(text)}"
            )
        assert code == PARSE_OK
        for r, k, a, b in slow:
            try:
                out[r, k] = float(self.data[a:b].strip().strip(b'"'))
            except ValueError:
                raise LogError(
                    f"{self.path}: line {self.line_of(int(r))}, "
                    f"column {self.columns[wanted[k]]!r}: "
                    f"expected a number, found {quote(self.data[a:b])}"
                ) from None
        if rows == 0:
            raise LogError(f"{self.path}: no data rows below the header {self.shown_columns()}")
        return out[:rows]

    def _field(self, row: int, col: int) -> str:
        """Field ``col`` of data row ``row`` (from at most ``max_line_bytes`` of the line)."""
        _, start, end = self._locate(row)
        raw = self.data[start : min(end, start + self.limits.max_line_bytes)]
        text = raw.decode("utf-8", errors="replace")
        fields = split_fields(text)
        return fields[col] if col < len(fields) else text
