"""Ingestion: logs of joint motion and base wrenches from CSV and ROS 2 MCAP files.

>>> from ident.ingest import read_log, write_log, inspect_file   # doctest: +SKIP
>>> log = read_log("datasets/logs/planar3_excitation.mcap", robot=planar3())  # doctest: +SKIP

Public API: :class:`Log`, :func:`read_log`, :func:`write_log`, :func:`read_csv`,
:func:`read_csv_pair`, :func:`write_csv`, :func:`write_csv_pair`, :func:`read_mcap`,
:func:`write_mcap`, :func:`write_mcap_streams`, :func:`inspect_file`, :func:`align`.
"""

from ident.ingest.align import JointStream, WrenchStream, align
from ident.ingest.csv_io import read_csv, read_csv_pair, write_csv, write_csv_pair
from ident.ingest.dispatch import read_log, write_log
from ident.ingest.inspect import inspect_file
from ident.ingest.log import WRENCH_AXES, Log, LogWarning
from ident.ingest.mcap_read import read_mcap, read_mcap_streams
from ident.ingest.mcap_write import write_mcap, write_mcap_streams

__all__ = [
    "WRENCH_AXES",
    "JointStream",
    "Log",
    "LogWarning",
    "WrenchStream",
    "align",
    "inspect_file",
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
]
