"""The raw side of CSV logs: a file as a header and float columns, parsed by numpy or pandas.

:class:`CsvTable` reads the head of a file to find its layout, then parses the columns. The
common case -- UTF-8, a ``,``/``;``/tab or blank separator, a decimal point, numbers only, no
quotes, comments or blank lines below the header, up to :data:`NUMPY_MAX_BYTES` -- is parsed by
:func:`numpy.loadtxt` (numbers correctly rounded, like :func:`float`), without importing pandas
(0.3 s); everything else, and any file numpy does not parse to the header's columns, by
:func:`pandas.read_csv` (C engine; the same numbers), which also names a bad line. Both give the
same floats (``tests/ingest/test_ingest_csv_fast.py``). What a user's export may look like:

- separator: found from the header line: ``,``, ``;`` or tab (the most frequent outside
  quotes), else runs of blanks (space-aligned tables);
- decimal comma: with ``;``, tab or blank separators, when the first data row writes its
  numbers ``1,5`` (spreadsheet exports in many locales);
- comments: lines starting with ``#`` before the header and in the body are skipped, and
  ``# ...`` ends a data line; a header written as a comment (``numpy.savetxt(header=...)``:
  ``# t,q1,...`` above numbers) is taken as the header;
- blank lines are skipped; fields may be quoted and padded with blanks;
- encodings: UTF-8 with or without a byte-order mark, UTF-16/32 with one; a file whose head is
  not UTF-8 is read as Latin-1 (the numbers are ASCII in every encoding).

The parse is strict: a field of a read column that is not a number, or a line with another
number of fields than the header, raises a :class:`~ident.errors.LogError` naming the file,
the line and the column (the diagnosis of a failed parse reads the file again with Python's
:mod:`csv`, which knows the line numbers). ``nan`` is refused there too; ``inf`` is returned
(the log validation rejects it by name). Columns that are not read may hold text.
"""

from __future__ import annotations

import codecs
import csv
import io
import os
import re
import sys
import warnings
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ident.errors import LogError
from ident.ingest.files import quote, quote_list, regular_file
from ident.limits import ReadLimits, limits_or_default

_HEAD_BYTES = 1 << 16
NUMPY_MAX_BYTES = 16 << 20
"""Files up to this size are parsed by numpy when they can be (and pandas is not imported yet):
numpy's parser takes about 0.4 us per number, pandas' 0.1 us after its 0.3 s of import, so
beyond ~20 MB pandas is faster even counting its import."""
ENGINES: tuple[str, ...] = ("auto", "numpy", "pandas")
_CHUNK_VALUES = 8 << 20  # values per chunk of rows (64 MB of float64)
_SEPARATORS = (",", ";", "\t")
_BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32"),
    (codecs.BOM_UTF32_BE, "utf-32"),
    (codecs.BOM_UTF8, "utf-8-sig"),
    (codecs.BOM_UTF16_LE, "utf-16"),
    (codecs.BOM_UTF16_BE, "utf-16"),
)
#: what the C parser reads as a number (blanks around allowed): decimal, exponent, infinities
_NUMBER = re.compile(
    r"^\s*[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf(?:inity)?)\s*$", re.IGNORECASE
)
#: what pandas raises for a file it does not parse (its ParserError, EmptyDataError and
#: UnicodeDecodeError are ValueErrors)
_PANDAS_ERRORS = (ValueError, IndexError, OverflowError, csv.Error)
# Python's csv refuses fields over 128 KiB by default; the size of a file is bounded by
# ReadLimits.max_csv_bytes instead (a long field is then a bad number, named as such)
csv.field_size_limit(max(csv.field_size_limit(), 2**31 - 1))
_DECIMAL_COMMA = re.compile(r"^\s*[+-]?(?:\d+,\d*|,\d+)(?:[eE][+-]?\d+)?\s*$")


class Dialect(NamedTuple):
    """How a file writes its table.

    Attributes
    ----------
    encoding : str
    sep : str or None
        The field separator; None for runs of blanks.
    decimal : str
        ``"."`` or ``","``.
    header_line : int
        1-based line of the header; the data follow it.
    """

    encoding: str
    sep: str | None
    decimal: str
    header_line: int


def _encoding(head: bytes) -> str:
    for bom, name in _BOMS:
        if head.startswith(bom):
            return name
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not merely a character cut at the end of the head
            return "latin-1"
    return "utf-8"


def _is_comment(line: str) -> bool:
    return line.lstrip().startswith("#")


def _separator(header: str) -> str | None:
    counts = {}
    for sep in _SEPARATORS:  # outside double quotes
        counts[sep] = sum(part.count(sep) for part in header.split('"')[::2])
    best = max(_SEPARATORS, key=lambda s: counts[s])
    if counts[best]:
        return best
    return None if len(header.split()) > 1 else ","


def split_fields(line: str, sep: str | None = ",") -> list[str]:
    """The fields of one line, split at ``sep`` outside double quotes (at runs of blanks for
    None), stripped of blanks and of their quotes."""
    line = line.rstrip("\r\n")
    if sep is None:
        return line.split()
    return [f.strip() for f in next(csv.reader([line], delimiter=sep, skipinitialspace=True))]


def _numeric(fields: list[str], decimal: str) -> bool:
    pattern = _NUMBER if decimal == "." else _DECIMAL_COMMA
    return bool(fields) and all(pattern.match(f) or _NUMBER.match(f) for f in fields if f)


class CsvTable:
    """The header of a CSV file and its columns on demand.

    Parameters
    ----------
    path : str or path-like
        The file, or the name of ``data`` in messages when ``data`` is given.
    data : bytes, optional
        The file's bytes, already read (a log fetched from a URL).
    limits : ReadLimits, optional
        ``max_csv_bytes`` (checked before anything is read), ``max_line_bytes`` (the header
        line, found within that many bytes or refused) and ``max_columns``; default
        :data:`~ident.limits.DEFAULT_LIMITS`.

    Attributes
    ----------
    path : str
    columns : list of str
        The header's column names.
    dialect : Dialect
    size_bytes : int
    """

    def __init__(
        self,
        path: str | os.PathLike,
        data: bytes | None = None,
        limits: ReadLimits | None = None,
    ) -> None:
        self.path = os.fspath(path)
        self.data = data
        self.limits = limits_or_default(limits)
        if data is None:
            self.source, self.size_bytes = regular_file(path, "CSV file")
        else:
            self.source, self.size_bytes = None, len(data)
        if self.size_bytes > self.limits.max_csv_bytes:
            raise LogError(
                f"{self.path}: the CSV file is {self.size_bytes} bytes, more than the limit of "
                f"{self.limits.max_csv_bytes} (max_csv_bytes)"
            )
        try:
            with self._binary() as fh:
                encoding, lines = _head_lines(fh, self.path, self.limits.max_line_bytes)
        except OSError as exc:
            raise LogError(f"{self.path}: cannot read ({exc.strerror or exc})") from None
        self.columns, self.dialect, self._first_row = _layout(self.path, lines, encoding)
        header_bytes = len(lines[self.dialect.header_line - 1].encode("utf-8", errors="replace"))
        if header_bytes > self.limits.max_line_bytes:
            raise LogError(
                f"{self.path}: the header line is longer than {self.limits.max_line_bytes} "
                f"bytes (max_line_bytes); it starts {quote(lines[self.dialect.header_line - 1])}"
            )
        if len(self.columns) > self.limits.max_columns:
            raise LogError(
                f"{self.path}: the header has {len(self.columns)} columns, more than the limit "
                f"of {self.limits.max_columns} (max_columns); it starts "
                f"{quote(', '.join(self.columns))}"
            )
        lower = [c.lower() for c in self.columns]
        if len(set(lower)) != len(lower):
            dup = sorted({c for c in self.columns if lower.count(c.lower()) > 1})
            raise LogError(f"{self.path}: duplicate column names {quote_list(dup)}")
        self.index = {c.lower(): i for i, c in enumerate(self.columns)}

    def _binary(self):
        """The file opened for reading bytes (its ``data`` when given)."""
        return io.BytesIO(self.data) if self.data is not None else open(self.source, "rb")

    def _source(self):
        """What :func:`pandas.read_csv` reads: the path, or the bytes as a file."""
        return io.BytesIO(self.data) if self.data is not None else self.source

    def shown_columns(self) -> str:
        """The column names for a message (cut to ~100 characters)."""
        return quote_list(self.columns)

    def find(self, name: str) -> int | None:
        """The index of the column called ``name`` (case-insensitive), or None."""
        return self.index.get(name.lower())

    def first_row(self) -> list[str]:
        """The fields of the first data row (empty when there is none)."""
        return list(self._first_row)

    def _data_lines(self) -> Iterator[tuple[int, list[str]]]:
        """``(line number, fields)`` of every data row, read by Python (the slow, exact way)."""
        d = self.dialect
        with io.TextIOWrapper(
            self._binary(), encoding=d.encoding, errors="replace", newline=""
        ) as fh:
            for _ in range(d.header_line):
                fh.readline()
            if d.sep is None:
                for number, line in enumerate(fh, d.header_line + 1):
                    line = line.split("#", 1)[0]
                    if line.strip():
                        yield number, line.split()
                return
            reader = csv.reader(fh, delimiter=d.sep, skipinitialspace=True)
            for fields in reader:
                if fields and fields[0].lstrip().startswith("#"):
                    continue
                fields = _cut_comment(fields)
                if len(fields) > 1 or (fields and fields[0].strip()):  # not a blank line
                    yield d.header_line + reader.line_num, [f.strip() for f in fields]

    def line_of(self, row: int) -> int:
        """1-based file line of data row ``row`` (blank and comment lines are skipped); past
        the last row, the line after the file's last line end."""
        for i, (number, _) in enumerate(self._data_lines()):
            if i == row:
                return number
        with self._binary() as fh:
            return 1 + sum(block.count(b"\n") for block in iter(lambda: fh.read(1 << 20), b""))

    def parse(self, wanted: list[int], engine: str = "auto") -> NDArray[np.float64]:
        """The columns ``wanted`` (file indices) as floats, shape (rows, len(wanted)),
        Fortran-ordered (each column contiguous) and read-only (often a view of the block
        pandas parsed, which nothing else holds).

        ``engine``: ``"auto"`` (numpy for the common case, see the module docstring and
        :data:`NUMPY_MAX_BYTES`, when pandas is not imported yet; else pandas), ``"numpy"``
        (numpy whenever the file is the common case, else pandas) or ``"pandas"``. The result
        does not depend on it. numpy parses every column (a column that is not numbers, a line
        with another number of fields, ``nan`` in a read column: pandas reads the file).

        With pandas, every column is tokenized, so that pandas checks the number of fields of
        every line (it does not with ``usecols``), and typed by pandas' inference (3.1 reads in
        parallel then; an explicit float dtype costs 60 % more): chunks of rows bound the
        memory of wide tables. Columns read as integers are read again as floats when they
        hold a zero (the sign of ``-0``). When a read column is not all numbers, or a column
        that starts with a number is not, the file is read again by Python to name the bad line
        and column; when that finds nothing wrong (a comment in a data line, padded quotes,
        stray bytes, huge integers), pandas reads the columns as floats with comments, blanks
        and encoding errors allowed.

        Raises
        ------
        LogError
            Naming the line and the column of the first field that is not a number (``nan``
            included), or the first line with another number of fields than the header.
        """
        if engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
        if engine == "numpy" or (
            engine == "auto" and "pandas" not in sys.modules and self.size_bytes <= NUMPY_MAX_BYTES
        ):
            values = self._parse_numpy(wanted)
            if values is not None:
                return _read_only(values)
        import pandas as pd  # ~0.3 s: only for CSV files that are not the common case

        first = self._first_row[: len(self.columns)]
        numeric = [c for c, f in enumerate(first) if _NUMBER.match(f)]
        try:
            return _read_only(self._read(pd, wanted, numeric))
        except _NotNumbers as exc:
            reason: Exception = exc
        except _PANDAS_ERRORS as exc:  # too many fields, bytes that are not UTF-8, ...
            reason = exc
        problem = self._diagnose(wanted, reason)
        if problem is not None:
            raise problem from None
        try:
            return _read_only(self._floats(pd, wanted, lenient=True).T)
        except _PANDAS_ERRORS as exc:
            raise LogError(f"{self.path}: does not parse as a CSV table ({exc})") from None

    def _parse_numpy(self, wanted: list[int]) -> NDArray[np.float64] | None:
        """The ``wanted`` columns by :func:`numpy.loadtxt`, as :meth:`parse` returns them; None
        when the file is not the common case (then pandas reads it, and names what is wrong)."""
        d = self.dialect
        if d.encoding not in ("utf-8", "utf-8-sig") or d.decimal != ".":
            return None
        with self._binary() as fh:
            raw = fh.read()
        start = _body_start(raw, d.header_line, d.encoding)
        if start is None:
            return None
        body = raw[start:]
        if b'"' in raw[:start] or b'"' in body or b"#" in body:  # quotes, comments: pandas
            return None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
                values = np.loadtxt(body.splitlines(), delimiter=d.sep, comments=None, ndmin=2,
                                    dtype=np.float64, encoding="latin-1")  # fmt: skip
        except (ValueError, IndexError, OverflowError, UnicodeError):
            return None
        if values.shape[0] == 0 or values.shape[1] != len(self.columns):
            return None
        out = np.empty((len(wanted), values.shape[0]))  # (k, rows): columns contiguous
        for k, c in enumerate(wanted):
            out[k] = values[:, c]
        if np.isnan(out).any():  # refused, with its line, by the pandas path
            return None
        return out.T

    def _options(self) -> dict:
        """The arguments of :func:`pandas.read_csv` for this file's dialect."""
        d = self.dialect
        return dict(
            sep=d.sep if d.sep is not None else r"\s+",
            decimal=d.decimal,
            header=None,
            names=range(len(self.columns)),
            index_col=False,
            skiprows=d.header_line,
            na_filter=False,
            encoding=d.encoding,
            engine="c",
        )

    def _read(self, pd, wanted: list[int], numeric: list[int]) -> NDArray[np.float64]:
        """The ``wanted`` columns, every column tokenized; :class:`_NotNumbers` when a
        ``wanted`` or ``numeric`` column holds something else than numbers."""
        n = len(self.columns)
        # in chunks of rows when most columns are not read (wide exports): bounded memory
        chunked = n > 2 * len(set(wanted))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", pd.errors.ParserWarning)
            frames = pd.read_csv(
                self._source(),
                chunksize=max(10_000, _CHUNK_VALUES // n) if chunked else None,
                **self._options(),
            )
            if chunked:
                with frames:
                    parts = [_numbers(chunk, wanted, numeric) for chunk in frames]
            else:
                parts = [_numbers(frames, wanted, numeric)]
        out = parts[0].values if len(parts) == 1 else np.concatenate([p.values for p in parts], 1)
        if out.shape[1] == 0:  # also what pandas gives for blank lines only
            raise LogError(f"{self.path}: no data rows below the header {self.shown_columns()}")
        redo = sorted(set().union(*(p.integer_zeros for p in parts)))
        if redo:  # "-0" read as the integer 0 has lost its sign: those columns as floats
            out = np.array(out)  # ours to write (the view of an all-float table is pandas')
            for k, values in zip(redo, self._floats(pd, [wanted[k] for k in redo]), strict=True):
                out[k] = values
        return out.T

    def _floats(self, pd, wanted: list[int], lenient: bool = False) -> NDArray[np.float64]:
        """The ``wanted`` columns read as floats, shape (k, rows); with ``lenient``, comments,
        blanks around quotes and bytes that are not text allowed."""
        used = sorted(set(wanted))
        options = self._options()
        if lenient:
            options.update(comment="#", skipinitialspace=True, encoding_errors="replace")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", pd.errors.ParserWarning)
            frame = pd.read_csv(self._source(), usecols=used, dtype=np.float64, **options)
        if len(frame) == 0:
            raise LogError(f"{self.path}: no data rows below the header {self.shown_columns()}")
        return np.stack([frame[c].to_numpy(dtype=np.float64) for c in wanted])

    def _diagnose(self, wanted: list[int], exc: Exception) -> LogError | None:
        """The LogError of the first bad line of a file pandas did not parse, read again with
        Python's csv; None when every line has its fields and numbers in ``wanted``."""
        n = len(self.columns)
        for number, fields in self._data_lines():
            if len(fields) != n:
                return LogError(
                    f"{self.path}: line {number} has {'more' if len(fields) > n else 'fewer'} "
                    f"fields than the {n} columns of the header {self.shown_columns()}"
                )
            for c in wanted:
                text = fields[c]
                number_text = text if self.dialect.decimal == "." else text.replace(",", ".")
                if not _NUMBER.match(number_text):
                    where = f"{self.path}: line {number}, column {self.columns[c]!r}"
                    if text.strip().lower() in ("nan", "-nan", "+nan"):
                        return LogError(f"{where}: nan; expected finite numbers")
                    return LogError(f"{where}: expected a number, found {quote(text)}")
        return None


def _read_only(values: NDArray[np.float64]) -> NDArray[np.float64]:
    values.setflags(write=False)
    return values


class _NotNumbers(ValueError):
    """A column that should hold numbers holds something else."""


class _Numbers(NamedTuple):
    """The read columns of a chunk of rows."""

    values: NDArray[np.float64]  # (k, rows)
    integer_zeros: set[int]  # indices k of columns typed as integers that hold a 0


def _numbers(frame, wanted: list[int], numeric: list[int]) -> _Numbers:
    """The ``wanted`` columns of a frame as float rows."""
    if len(frame) == 0:  # no rows: pandas types the columns as text
        return _Numbers(np.empty((len(wanted), 0)), set())
    for c in (*wanted, *numeric):
        if frame[c].dtype.kind not in "fiu":  # not float, int or unsigned: text, booleans
            raise _NotNumbers(f"column {c} holds {frame[c].dtype} values")
    zeros = {
        k
        for k, c in enumerate(wanted)
        if frame[c].dtype.kind in "iu" and not np.all(frame[c].to_numpy())
    }
    first = wanted[0]
    if wanted == list(range(first, first + len(wanted))) and all(
        frame[c].dtype == np.float64 for c in range(len(frame.columns))
    ):  # a run of columns of an all-float table (what write_csv writes): a view, no copy
        values = frame.to_numpy(dtype=np.float64, copy=False).T[first : first + len(wanted)]
        return _Numbers(values, zeros)
    out = np.empty((len(wanted), len(frame)))
    for k, c in enumerate(wanted):
        out[k] = frame[c].to_numpy(dtype=np.float64)
    return _Numbers(out, zeros)


def _head_lines(fh, path: str, max_line_bytes: int) -> tuple[str, list[str]]:
    """The encoding and the first lines of a file, up to its second line of content (the first
    data row, cut to ``max_line_bytes``).

    Raises
    ------
    LogError
        When the header line is not complete within ``max_line_bytes`` (the rest of the file
        is not read).
    """
    data = fh.read(_HEAD_BYTES)
    encoding = _encoding(data)
    while True:
        chunk = fh.read(max(_HEAD_BYTES, len(data)))
        data += chunk
        lines = data.decode(encoding, errors="replace").lstrip("\ufeff").splitlines()
        if not chunk:  # the whole file
            return encoding, lines
        complete = lines[:-1]  # the last line may be cut
        content = sum(1 for ln in complete if ln.strip() and not _is_comment(ln))
        if content >= 2:
            return encoding, complete
        if len(data) - data.rfind(b"\n") - 1 > max_line_bytes:  # the unfinished line
            if content == 0:
                raise LogError(
                    f"{path}: the header line is longer than {max_line_bytes} bytes "
                    f"(max_line_bytes); it starts {quote(data)}"
                )
            return encoding, [*complete, lines[-1][:max_line_bytes]]


def _body_start(raw: bytes, header_line: int, encoding: str) -> int | None:
    """The byte offset of the line after the header (line ``header_line``) in a file whose
    lines end with ``\n`` (or ``\r\n``); None when the lines end otherwise (a lone ``\r``,
    or a character that :meth:`str.splitlines` also takes as a line end)."""
    start = 0
    for _ in range(header_line):
        end = raw.find(b"\n", start)
        if end < 0:
            return None
        start = end + 1
    head = raw[:start].decode(encoding, errors="replace").lstrip("\ufeff")
    if len(head.splitlines()) != header_line:
        return None
    return start


def _cut_comment(fields: list[str]) -> list[str]:
    """Fields up to a ``#`` that starts a comment (what pandas' ``comment="#"`` cuts)."""
    for i, field in enumerate(fields):
        if "#" in field:
            return [*fields[:i], field.split("#", 1)[0]]
    return fields


def _layout(path: str, lines: list[str], encoding: str) -> tuple[list[str], Dialect, list[str]]:
    """Columns, dialect and first data row from the first lines of a file."""
    numbered = [(i + 1, ln) for i, ln in enumerate(lines)]
    content = [(i, ln) for i, ln in numbered if ln.strip() and not _is_comment(ln)]
    if not content:
        raise LogError(f"{path}: empty file or empty header line; expected CSV column names")
    header_line, header = content[0]
    sep = _separator(header)
    columns = split_fields(header, sep)
    first = split_fields(content[1][1], sep) if len(content) > 1 else []
    if _numeric(columns, "."):  # numbers on the first line: a header written as a comment?
        comments = [(i, ln) for i, ln in numbered[: header_line - 1] if _is_comment(ln)]
        if comments:
            i, ln = comments[-1]
            named = split_fields(ln.lstrip()[1:], sep)
            if len(named) == len(columns) and not _numeric(named, "."):
                header_line, columns, first = i, named, columns
    decimal = "."
    if (
        sep != ","
        and any(_DECIMAL_COMMA.match(f) for f in first)
        and not any("." in f for f in first if _NUMBER.match(f))
    ):
        decimal = ","
    if not any(columns):
        raise LogError(f"{path}: empty file or empty header line; expected CSV column names")
    return columns, Dialect(encoding, sep, decimal, header_line), first
