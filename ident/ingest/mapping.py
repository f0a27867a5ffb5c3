"""Which parts of a log file are the joints, the wrench and the time: :class:`LogMapping`.

One options object, parsed once from the user's words and used the same way by the CLI
(``--columns``, ``--joint-topic``, ``--wrench-topic``, ``--time-source``), the HTTP API
(``columns``, ``joint_topic``, ``wrench_topic``, ``time_source`` in ``POST /logs`` and
``POST /estimates``) and :func:`~ident.ingest.dispatch.read_log` through
:meth:`LogMapping.read`.

- ``columns``: a :class:`~ident.ingest.columns.ColumnMap` (CSV column names, e.g.
  ``q={joint}_pos,dq={joint}_vel,tau={joint}_effort,fx=force.x,t=time``);
- ``joint_topic``, ``wrench_topic``: MCAP topics of the ``JointState`` and ``WrenchStamped``
  messages (default: the one topic of each type in the bag, whatever its name; without a
  wrench topic the bag is joint data only);
- ``time_source``: MCAP stamps from ``header.stamp`` (default) or the log time.

Examples
--------
>>> mapping = LogMapping.parse(columns="q={joint}_pos,dq={joint}_vel", time_source="header")
>>> mapping.words
{'columns': 'q={joint}_pos,dq={joint}_vel'}
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ident.errors import InputError
from ident.ingest.columns import ColumnMap
from ident.ingest.dispatch import read_log
from ident.ingest.log import Log
from ident.ingest.mcap.read import TIME_SOURCES

MAPPING_OPTIONS: tuple[str, ...] = ("columns", "joint_topic", "wrench_topic", "time_source")
"""The words of a mapping, the same in the CLI (``--joint-topic``), the API and the websocket."""


def _topic(value: str | None, what: str) -> str | None:
    if value is None:
        return None
    text = str(value).strip()
    if not text or len(text) > 256 or any(ch.isspace() for ch in text):
        raise InputError(f"{what} must be a topic name without spaces, got {value!r}")
    return text


@dataclass(frozen=True)
class LogMapping:
    """Where the roles of a log are in a file.

    Parameters
    ----------
    columns : ColumnMap
    joint_topic, wrench_topic : str, optional
        None: picked by message type.
    time_source : {"header", "log"}
    """

    columns: ColumnMap = field(default_factory=ColumnMap)
    joint_topic: str | None = None
    wrench_topic: str | None = None
    time_source: str = "header"

    @classmethod
    def parse(
        cls,
        columns: str | Mapping[str, Any] | ColumnMap | None = None,
        *,
        joint_topic: str | None = None,
        wrench_topic: str | None = None,
        time_source: str | None = None,
    ) -> LogMapping:
        """The mapping from the user's words (see the module documentation).

        Raises
        ------
        InputError
            On a malformed column map, a topic with spaces, or an unknown time source.
        """
        source = "header" if time_source is None else str(time_source).strip().lower()
        if source not in TIME_SOURCES:
            raise InputError(f"time_source must be one of {TIME_SOURCES}, got {time_source!r}")
        return cls(
            columns=ColumnMap.parse(columns),
            joint_topic=_topic(joint_topic, "joint_topic"),
            wrench_topic=_topic(wrench_topic, "wrench_topic"),
            time_source=source,
        )

    @classmethod
    def from_words(cls, words: Mapping[str, Any] | None) -> LogMapping:
        """The mapping of a JSON object of :data:`MAPPING_OPTIONS` (e.g. an HTTP request)."""
        words = dict(words or {})
        unknown = sorted(set(words) - set(MAPPING_OPTIONS))
        if unknown:
            raise InputError(f"unknown mapping options {unknown}; expected {MAPPING_OPTIONS}")
        return cls.parse(**words)

    @property
    def words(self) -> dict[str, Any]:
        """The options that differ from the defaults, as :meth:`from_words` takes them."""
        out: dict[str, Any] = {}
        if self.columns != ColumnMap():
            out["columns"] = str(self.columns)
        for name in ("joint_topic", "wrench_topic"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        if self.time_source != "header":
            out["time_source"] = self.time_source
        return out

    def override(self, other: LogMapping) -> LogMapping:
        """This mapping with the options ``other`` sets (not at their defaults) taken from it."""
        return LogMapping.from_words({**self.words, **other.words})

    def read_options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`~ident.ingest.dispatch.read_log` for this mapping."""
        return {
            "column_map": self.columns,
            "joint_topic": self.joint_topic,
            "wrench_topic": self.wrench_topic,
            "time_source": self.time_source,
        }

    def read(
        self, path: str | os.PathLike | Sequence[str | os.PathLike], *, robot: Any = None, **kw
    ) -> Log:
        """:func:`~ident.ingest.dispatch.read_log` of ``path`` under this mapping.

        Other keywords (``align``, ``rate``, ``clock_offset``, ``max_gap_periods``) go to
        :func:`~ident.ingest.dispatch.read_log`.
        """
        return read_log(path, robot=robot, **self.read_options(), **kw)
