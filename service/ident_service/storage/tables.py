"""SQLAlchemy tables: robots, logs, estimation jobs (with their results).

Rows only ever point at files already in the blob store (see :mod:`ident_service.storage.blobs`), so
a crash between writing a file and inserting its row leaves an unused file, never a dangling row.
"""

from __future__ import annotations

import datetime as dt

from sqlalchemy import JSON, DateTime, Float, ForeignKey, Index, Integer, String, Text, func
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column
from sqlalchemy.types import TypeDecorator


def utcnow() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite stores them naive)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is not None and value.tzinfo is None:
            raise ValueError("naive datetime; store UTC-aware datetimes")
        return None if value is None else value.astimezone(dt.UTC)

    def process_result_value(self, value, dialect):
        if value is not None and value.tzinfo is None:
            return value.replace(tzinfo=dt.UTC)
        return value


class Base(DeclarativeBase):
    """Declarative base of the service's tables."""


class RobotRow(Base):
    """A robot uploaded as a URDF plus its sensor description.

    ``name`` is unique per owner (index ``ux_robots_owner_name`` on ``owner_key`` and
    ``name``): a robot is referred to by its id or its name. ``owner_key`` is the name of the
    principal that uploaded it (:mod:`ident_service.ownership`; None on an open service).
    """

    __tablename__ = "robots"

    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    owner_key: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    urdf_sha256: Mapped[str] = mapped_column(String(64))
    sensor: Mapped[dict] = mapped_column(JSON)
    gravity: Mapped[list] = mapped_column(JSON)
    joint_names: Mapped[list] = mapped_column(JSON)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


class LogRow(Base):
    """An uploaded log file (CSV or MCAP) and its ``ident inspect`` summary.

    One row per content and owner: ``(owner_key, sha256)`` is unique (index
    ``ux_logs_owner_sha256``), so concurrent uploads of the same bytes by one principal make
    one row, and another principal's upload of them its own row (the file is shared).
    """

    __tablename__ = "logs"

    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    sha256: Mapped[str] = mapped_column(String(64))
    owner_key: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    format: Mapped[str] = mapped_column(String(8))
    filename: Mapped[str] = mapped_column(String(255))
    size: Mapped[int] = mapped_column(Integer)
    summary: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)


class JobRow(Base):
    """An estimation job: its request, state, and result once done.

    ``status`` is one of ``queued``, ``running``, ``done``, ``failed``, ``interrupted``
    (the service stopped while the job was queued or running), ``cancelled`` (by
    ``POST /estimates/{id}/cancel``); the last three can be re-run.
    ``owner`` is the server process that queued it (:mod:`ident_service.owner`), which renews
    ``heartbeat_at`` while the job is queued or running; only that process runs the job and
    writes its outcome, and only a job whose owner is gone is marked interrupted.
    ``owner_key`` is the name of the principal that created the job (another thing:
    :mod:`ident_service.ownership`; None on an open service).
    """

    __tablename__ = "jobs"

    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    status: Mapped[str] = mapped_column(String(16), index=True)
    request: Mapped[dict] = mapped_column(JSON)
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    error_type: Mapped[str | None] = mapped_column(String(64), nullable=True)
    figures: Mapped[list] = mapped_column(JSON, default=list)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    duration_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime(), default=utcnow)
    started_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    owner: Mapped[str | None] = mapped_column(String(200), nullable=True, index=True)
    heartbeat_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    owner_key: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)


def _no_owner_is_one_owner(column):
    """NULL owners as one value in a unique index (NULLs are distinct there otherwise)."""
    return func.coalesce(column, "")


#: Unique per owner: one row per content (logs), one robot per name.
Index("ux_logs_owner_sha256", _no_owner_is_one_owner(LogRow.owner_key), LogRow.sha256, unique=True)
Index("ux_robots_owner_name", _no_owner_is_one_owner(RobotRow.owner_key), RobotRow.name,
      unique=True)  # fmt: skip

#: Columns added after the first release: added to an older database at start-up.
ADDED_COLUMNS: dict[str, tuple[str, ...]] = {
    "jobs": ("owner", "heartbeat_at", "owner_key"),
    "logs": ("owner_key",),
    "robots": ("owner_key",),
}
#: Indexes of former versions, replaced by the per-owner ones above: dropped at start-up.
DROPPED_INDEXES: tuple[str, ...] = ("ux_logs_sha256", "ux_robots_name")


class JobLogRow(Base):
    """Which logs a job reads, in order."""

    __tablename__ = "job_logs"

    job_id: Mapped[str] = mapped_column(ForeignKey("jobs.id"), primary_key=True)
    position: Mapped[int] = mapped_column(Integer, primary_key=True)
    log_id: Mapped[str] = mapped_column(ForeignKey("logs.id"))
