"""Ingestion: logs of joint motion and base wrenches from CSV files and ROS 2 bags.

The formats live in :mod:`ident.ingest.mcap`, :mod:`ident.ingest.rosbag2` (rosbag2 folders
through their ``metadata.yaml``: MCAP or sqlite3 storage, split bags, zips of folders) and
:mod:`ident.ingest.csv`; the format-free parts here: :mod:`~ident.ingest.log` (the
:class:`Log`), :mod:`~ident.ingest.align` (two streams onto one time base),
:mod:`~ident.ingest.columns` (:class:`ColumnMap`, which column holds which role),
:mod:`~ident.ingest.mapping` (:class:`LogMapping`, the user's mapping options: columns,
topics, time source), :mod:`~ident.ingest.dispatch` (the reader or writer from the file
name), :mod:`~ident.ingest.inspect` (summaries of files) and :mod:`~ident.ingest.files`
(opening files within their limits).

>>> from ident.ingest import read_log, write_log, inspect_file   # doctest: +SKIP
>>> log = read_log("datasets/logs/planar3_excitation.mcap", robot=planar3())  # doctest: +SKIP
>>> mapping = LogMapping.parse("q={joint}_pos,dq={joint}_vel,tau={joint}_effort")
>>> log = mapping.read("panda_exciting_traj1.csv", robot=panda)  # doctest: +SKIP

Every reader takes ``limits=`` (a :class:`~ident.limits.ReadLimits`, re-exported here): what
reading an untrusted file may cost, checked before the work.

Public API: :class:`Log`, :class:`ColumnMap`, :class:`LogMapping`, :class:`ReadLimits`,
:func:`read_log`, :func:`read_bag`,
:func:`write_log`, :func:`read_csv`, :func:`read_csv_pair`, :func:`write_csv`,
:func:`write_csv_pair`, :func:`read_mcap`, :func:`write_mcap`, :func:`write_mcap_streams`,
:func:`inspect_file`, :func:`align`.
"""

from ident.ingest.align import JointStream, WrenchStream, align
from ident.ingest.columns import COLUMN_MAPS, ColumnMap, ColumnRoles
from ident.ingest.csv import read_csv, read_csv_pair, write_csv, write_csv_pair, write_table
from ident.ingest.dispatch import read_log, write_log
from ident.ingest.inspect import inspect_file
from ident.ingest.log import WRENCH_AXES, Log, LogWarning
from ident.ingest.mapping import MAPPING_OPTIONS, LogMapping
from ident.ingest.mcap import read_mcap, read_mcap_streams, write_mcap, write_mcap_streams
from ident.ingest.rosbag2 import read_bag, read_bag_streams
from ident.limits import DEFAULT_LIMITS, ReadLimits

__all__ = [
    "COLUMN_MAPS",
    "DEFAULT_LIMITS",
    "MAPPING_OPTIONS",
    "WRENCH_AXES",
    "ColumnMap",
    "ColumnRoles",
    "JointStream",
    "Log",
    "LogMapping",
    "LogWarning",
    "ReadLimits",
    "WrenchStream",
    "align",
    "inspect_file",
    "read_bag",
    "read_bag_streams",
    "read_csv",
    "read_csv_pair",
    "read_log",
    "read_mcap",
    "read_mcap_streams",
    "write_csv",
    "write_csv_pair",
    "write_log",
    "write_mcap",
    "write_mcap_streams",
    "write_table",
]
