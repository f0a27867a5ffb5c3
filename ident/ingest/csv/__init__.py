"""CSV logs: one wide file, or a joints file and a wrench file with their own stamps.

Modules: :mod:`~ident.ingest.csv.table` (a file as a header and float columns, parsed by
:func:`numpy.loadtxt` in the common case, else :func:`pandas.read_csv`; separators, decimal
commas, comments and encodings found from the file)
and :mod:`~ident.ingest.csv.io` (column layouts and maps, reading and writing logs).
"""

from ident.ingest.csv.io import (
    COLUMN_MAPS,
    read_csv,
    read_csv_pair,
    write_csv,
    write_csv_pair,
    write_table,
)

__all__ = ["COLUMN_MAPS", "read_csv", "read_csv_pair", "write_csv", "write_csv_pair", "write_table"]
