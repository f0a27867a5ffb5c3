"""``read_log`` and ``write_log``: pick the reader or writer from the file name.

Bags (``.mcap``, ``.db3``, rosbag2 folders and their ``.zip``) go to
:func:`ident.ingest.rosbag2.read_bag`, ``.csv`` files to the CSV readers.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ident.errors import LogError
from ident.ingest.align import DEFAULT_MAX_GAP_PERIODS
from ident.ingest.columns import ColumnMap
from ident.ingest.csv.io import read_csv, read_csv_pair, write_csv, write_csv_pair
from ident.ingest.log import Log
from ident.ingest.mcap.read import read_mcap
from ident.ingest.mcap.write import write_mcap
from ident.ingest.rosbag2 import BAG_SUFFIXES, is_bag, read_bag
from ident.ingest.urls import MAX_URL_BYTES, fetch, is_url
from ident.limits import ReadLimits

PathLike = str | os.PathLike
FORMATS: tuple[str, ...] = (".csv", *BAG_SUFFIXES)
"""File suffixes read as logs (and folders: rosbag2 bags)."""


def _pair(path: Any) -> tuple[PathLike, PathLike] | None:
    if isinstance(path, Sequence) and not isinstance(path, str | bytes) and len(path) == 2:
        return path[0], path[1]
    return None


def read_log(
    path: PathLike | Sequence[PathLike],
    *,
    robot: Any = None,
    joint_topic: str | None = None,
    wrench_topic: str | None = None,
    column_map: ColumnMap | Mapping[str, Any] | str | None = None,
    time_source: str = "header",
    align: str = "wrench_to_joints",
    rate: float | None = None,
    clock_offset: float = 0.0,
    max_gap_periods: float = DEFAULT_MAX_GAP_PERIODS,
    max_url_bytes: int = MAX_URL_BYTES,
    limits: ReadLimits | None = None,
) -> Log:
    """Read a log from a ROS 2 bag, a wide ``.csv``, or a CSV pair.

    Parameters
    ----------
    path : path-like, URL, or a pair ``(joints_csv, wrench_csv)``
        A bag is an ``.mcap`` or ``.db3`` file, a rosbag2 folder as ROS 2 writes it (read
        through its ``metadata.yaml``: MCAP or sqlite3 storage, split into several files or
        not), or a ``.zip`` of such a folder; see :mod:`ident.ingest.rosbag2`. A URL
        (``file://``, ``memory://``, ``s3://`` with s3fs: any :mod:`fsspec` filesystem) names
        one ``.mcap`` or ``.csv`` file (:mod:`ident.ingest.urls`).
    robot : Robot, optional
        Joints matched to the robot's by name and put in its order; wrench on its sensor's axes.
    joint_topic, wrench_topic : str, optional
        MCAP topics of ``sensor_msgs/msg/JointState`` and ``geometry_msgs/msg/WrenchStamped``
        (default: the one topic of each type in the bag, whatever its name; no wrench topic
        means joint data only).
    column_map : ColumnMap, str or mapping, optional
        Which CSV column is which (:meth:`ident.ingest.columns.ColumnMap.parse`, e.g.
        ``"q={joint}_pos,dq={joint}_vel,tau={joint}_effort"``).
    time_source : {"header", "log"}
        MCAP: ``header.stamp`` or the log time.
    align : {"wrench_to_joints", "uniform"}
        Interpolate the wrench onto the joint stamps, or both onto a grid at ``rate`` Hz.
    rate : float, optional
        Grid rate of ``align="uniform"``, Hz (default: the joint rate).
    clock_offset : float
        Added to the wrench stamps, s (MCAP and CSV pairs).
    max_gap_periods : float
        A step longer than this many median periods splits the log into segments.
    max_url_bytes : int
        Largest file fetched by URL into memory, bytes.
    limits : ReadLimits, optional
        What reading may cost: decompressed bytes, line length, columns, file sizes (default
        :data:`~ident.limits.DEFAULT_LIMITS`).

    Raises
    ------
    LogError
        On an unknown format, any malformed input (the message names the file), or input
        that exceeds a limit.
    """
    pair = _pair(path)
    opts = dict(align_mode=align, rate=rate, max_gap_periods=max_gap_periods)
    if pair is None and is_url(path):
        path, suffix, data = fetch(path, max_url_bytes)  # a local path, or the URL and its bytes
        if data is not None:
            return _read_fetched(
                path, suffix, data, robot, joint_topic, wrench_topic, column_map, time_source,
                clock_offset, opts, limits,
            )  # fmt: skip
    bag = pair is None and is_bag(path)
    if time_source != "header" and not bag:
        raise LogError(
            f"{path}: time_source={time_source!r} applies to ROS 2 bags (MCAP files only, or "
            "rosbag2 folders), not to CSV logs"
        )
    if pair is not None:
        return read_csv_pair(
            pair[0],
            pair[1],
            robot=robot,
            column_map=column_map,
            clock_offset=clock_offset,
            limits=limits,
            **opts,
        )
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        if clock_offset != 0.0:
            raise LogError(
                f"{path}: a wide CSV has one time column, a clock_offset needs two streams "
                "(use the two-file layout)"
            )
        return read_csv(path, robot=robot, column_map=column_map, limits=limits, **opts)
    if bag:
        return read_bag(
            path,
            robot=robot,
            joint_topic=joint_topic,
            wrench_topic=wrench_topic,
            time_source=time_source,
            clock_offset=clock_offset,
            limits=limits,
            **opts,
        )
    raise LogError(
        f"{path}: unknown log format {suffix or '(no extension)'!r}; expected one of {FORMATS}"
    )


def _read_fetched(
    url, suffix, data, robot, joint_topic, wrench_topic, column_map, time_source, clock_offset,
    opts, limits,
) -> Log:  # fmt: skip
    """:func:`read_log` of a file fetched by URL (its bytes in memory)."""
    if suffix == ".csv":
        if time_source != "header":
            raise LogError(f"{url}: time_source={time_source!r} applies to MCAP files only")
        if clock_offset != 0.0:
            raise LogError(f"{url}: a wide CSV has one time column, it takes no clock_offset")
        return read_csv(url, robot=robot, column_map=column_map, data=data, limits=limits, **opts)
    if suffix == ".mcap":
        return read_mcap(
            url, robot=robot, joint_topic=joint_topic, wrench_topic=wrench_topic,
            time_source=time_source, clock_offset=clock_offset, data=data, limits=limits, **opts,
        )  # fmt: skip
    raise LogError(
        f"{url}: unknown log format {suffix or '(no extension)'!r}; expected .csv or .mcap "
        "(a URL names one file)"
    )


def write_log(log: Log, path: PathLike | Sequence[PathLike], **options: Any) -> None:
    """Write ``log`` as ``.csv`` (wide), ``.mcap`` (ROS 2 bag), or a CSV pair.

    Keyword options go to :func:`~ident.ingest.mcap.write.write_mcap` for MCAP files.
    """
    pair = _pair(path)
    if pair is not None:
        write_csv_pair(log, pair[0], pair[1])
        return
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        write_csv(log, path)
    elif suffix == ".mcap":
        write_mcap(log, path, **options)
    else:
        raise LogError(
            f"{path}: unknown log format {suffix or '(no extension)'!r}; expected .csv or .mcap"
        )
