"""The database and the blob store of one service instance."""

from __future__ import annotations

import logging
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import create_engine, delete, event, func, inspect, select, text, update
from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

from ident_service.owner import owner_gone
from ident_service.storage.blobs import BlobStore
from ident_service.storage.tables import (
    ADDED_COLUMNS,
    DROPPED_INDEXES,
    Base,
    JobLogRow,
    JobRow,
    LogRow,
    RobotRow,
    utcnow,
)

log = logging.getLogger("ident_service.storage")
#: Every status of a job, in the order of its life.
STATUSES = ("queued", "running", "done", "failed", "interrupted", "cancelled")
UNFINISHED = ("queued", "running")
#: Statuses of the jobs ``POST /estimates/{id}/rerun`` runs again.
RERUNNABLE = ("interrupted", "failed", "cancelled")
CANCELLED_MESSAGE = (
    "cancelled by POST /estimates/{id}/cancel; POST /estimates/{id}/rerun runs it again"
)
INTERRUPTED_MESSAGE = (
    "the service stopped before the job finished; POST /estimates/{id}/rerun runs it again"
)


def new_id(prefix: str) -> str:
    """A random identifier such as ``log-3f9c2a1b7d4e5f60``."""
    return f"{prefix}-{secrets.token_hex(8)}"


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")  # readers do not block the writer
    cursor.execute("PRAGMA synchronous=NORMAL")  # durable with WAL across application crashes
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute("PRAGMA busy_timeout=10000")
    cursor.close()


class Storage:
    """Database engine, sessions and files under one data directory.

    Parameters
    ----------
    data_dir : Path
        Created if missing; blobs go to ``data_dir/blobs``.
    database_url : str
        SQLAlchemy URL.
    owner : str, optional
        Owner id of this process (:mod:`ident_service.owner`); its temporary files go to
        ``data_dir/tmp/<owner>``.
    """

    def __init__(self, data_dir: Path, database_url: str, owner: str | None = None) -> None:
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.blobs = BlobStore(self.data_dir / "blobs", owner=owner)
        self.jobs_dir = self.data_dir / "jobs"
        self.jobs_dir.mkdir(exist_ok=True)
        kwargs = {}
        if database_url.startswith("sqlite"):
            kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30}
        self.engine: Engine = create_engine(database_url, **kwargs)
        if database_url.startswith("sqlite"):
            event.listen(self.engine, "connect", _sqlite_pragmas)
        Base.metadata.create_all(self.engine)
        self._upgrade_schema()
        self._sessions = sessionmaker(self.engine, expire_on_commit=False)

    def _upgrade_schema(self) -> None:
        """Bring a database made by an older version up to date (added columns, indexes)."""
        inspector = inspect(self.engine)
        for table, columns in ADDED_COLUMNS.items():
            have = {c["name"] for c in inspector.get_columns(table)}
            for name in columns:
                if name in have:
                    continue
                column = Base.metadata.tables[table].c[name]
                ddl = column.type.compile(dialect=self.engine.dialect)
                with self.engine.begin() as conn:
                    conn.execute(text(f"ALTER TABLE {table} ADD COLUMN {name} {ddl}"))
                log.info("database: added column %s.%s", table, name)
        for table in ("logs", "robots"):
            have = self._index_names(table)
            for name in sorted(set(DROPPED_INDEXES) & have):
                with self.engine.begin() as conn:
                    conn.execute(text(f"DROP INDEX {name}"))
                log.info("database: dropped index %s (now per owner)", name)
        for index in [
            *LogRow.__table__.indexes,
            *RobotRow.__table__.indexes,
            *JobRow.__table__.indexes,
        ]:
            if index.name in self._index_names(index.table.name):
                continue
            try:
                index.create(self.engine)
            except (IntegrityError, OperationalError) as exc:  # duplicates from an old version
                log.warning("database: could not create %s: %s", index.name, exc.orig)

    def _index_names(self, table: str) -> set[str]:
        """The names of a table's indexes, expression indexes included (which SQLAlchemy
        does not reflect on SQLite)."""
        if self.engine.dialect.name == "sqlite":
            with self.engine.connect() as conn:
                rows = conn.execute(
                    text("SELECT name FROM sqlite_master WHERE type = 'index' AND tbl_name = :t"),
                    {"t": table},
                )
                return {row[0] for row in rows}
        return {i["name"] for i in inspect(self.engine).get_indexes(table)}

    @contextmanager
    def session(self) -> Iterator[Session]:
        """A session committed on success and rolled back on any error."""
        with self._sessions() as session:
            try:
                yield session
                session.commit()
            except BaseException:
                session.rollback()
                raise

    def job_dir(self, job_id: str) -> Path:
        """Folder of a job's figures (``job_id`` is a service-made identifier)."""
        return self.jobs_dir / job_id

    def progress_path(self, job_id: str) -> Path:
        """The progress record of a job (:mod:`ident_service.progress`), beside its folder."""
        return self.jobs_dir / f"{job_id}.progress.json"

    # -- job ownership -------------------------------------------------------------------------
    def _interrupt(self, s: Session, ids: list[str]) -> None:
        if ids:
            s.execute(
                update(JobRow)
                .where(JobRow.id.in_(ids), JobRow.status.in_(UNFINISHED))
                .values(status="interrupted", error=INTERRUPTED_MESSAGE, finished_at=utcnow())
            )

    def interrupt_orphans(self, stale_after: float) -> list[str]:
        """Mark interrupted the queued or running jobs whose owner is gone; their ids."""
        with self.session() as s:
            rows = s.execute(
                select(JobRow.id, JobRow.owner, JobRow.heartbeat_at).where(
                    JobRow.status.in_(UNFINISHED)
                )
            ).all()
            ids = [
                r.id for r in rows if owner_gone(r.owner, r.heartbeat_at, stale_after=stale_after)
            ]
            self._interrupt(s, ids)
        return ids

    def interrupt_owned(self, owner: str) -> list[str]:
        """Mark interrupted the queued or running jobs of ``owner`` (its shutdown)."""
        with self.session() as s:
            ids = list(
                s.scalars(
                    select(JobRow.id).where(JobRow.owner == owner, JobRow.status.in_(UNFINISHED))
                )
            )
            self._interrupt(s, ids)
        return ids

    def claim(self, job_id: str, owner: str) -> bool:
        """Atomically move a queued job of ``owner`` to running; False if it is not one."""
        now = utcnow()
        with self.session() as s:
            result = s.execute(
                update(JobRow)
                .where(JobRow.id == job_id, JobRow.owner == owner, JobRow.status == "queued")
                .values(status="running", started_at=now, heartbeat_at=now)
            )
        return result.rowcount == 1

    def requeue(self, job_id: str, owner: str) -> bool:
        """Atomically take an interrupted, failed or cancelled job for a re-run by ``owner``."""
        with self.session() as s:
            result = s.execute(
                update(JobRow)
                .where(JobRow.id == job_id, JobRow.status.in_(RERUNNABLE))
                .values(
                    status="queued",
                    owner=owner,
                    heartbeat_at=utcnow(),
                    error=None,
                    error_type=None,
                    result=None,
                    started_at=None,
                    finished_at=None,
                    attempts=func.coalesce(JobRow.attempts, 0) + 1,
                )
            )
        return result.rowcount == 1

    def heartbeat(self, owner: str) -> int:
        """Renew the heartbeat of every unfinished job of ``owner``; how many."""
        with self.session() as s:
            result = s.execute(
                update(JobRow)
                .where(JobRow.owner == owner, JobRow.status.in_(UNFINISHED))
                .values(heartbeat_at=utcnow())
            )
        return result.rowcount

    def finish(self, job_id: str, owner: str, outcome: dict[str, Any]) -> bool:
        """Record a job's outcome, if ``owner`` still owns it unfinished."""
        with self.session() as s:
            result = s.execute(
                update(JobRow)
                .where(JobRow.id == job_id, JobRow.owner == owner, JobRow.status.in_(UNFINISHED))
                .values(
                    status=outcome["status"],
                    result=outcome.get("estimate"),
                    error=outcome.get("error"),
                    error_type=outcome.get("error_type"),
                    figures=outcome.get("figures", []),
                    duration_s=outcome.get("duration_s"),
                    finished_at=utcnow(),
                )
            )
        return result.rowcount == 1

    def cancel(self, job_id: str) -> bool:
        """Atomically mark a queued or running job cancelled; False if it is not one.

        Its owner then never starts it (:meth:`claim` takes queued jobs only), stops its
        worker (:meth:`cancelled_among`), and cannot record an outcome (:meth:`finish`).
        """
        with self.session() as s:
            result = s.execute(
                update(JobRow)
                .where(JobRow.id == job_id, JobRow.status.in_(UNFINISHED))
                .values(status="cancelled", error=CANCELLED_MESSAGE, finished_at=utcnow())
            )
        return result.rowcount == 1

    def cancelled_among(self, job_ids: list[str]) -> set[str]:
        """Those of ``job_ids`` that are cancelled (a runner's running jobs, each beat)."""
        if not job_ids:
            return set()
        with self.session() as s:
            rows = s.scalars(
                select(JobRow.id).where(JobRow.id.in_(job_ids), JobRow.status == "cancelled")
            )
            return set(rows)

    # -- deletion ------------------------------------------------------------------------------
    def jobs_using_log(self, log_id: str) -> list[str]:
        """Ids of the jobs that read ``log_id``: to fit, or as their held-out log."""
        with self.session() as s:
            fit = s.scalars(select(JobLogRow.job_id).where(JobLogRow.log_id == log_id))
            held_out = s.scalars(
                select(JobRow.id).where(JobRow.request["validate_log_id"].as_string() == log_id)
            )
            return sorted(set(fit) | set(held_out))

    def jobs_using_robot(self, robot_id: str) -> list[str]:
        """Ids of the jobs run on robot ``robot_id`` (imported estimates only name a robot)."""
        with self.session() as s:
            rows = s.execute(
                select(JobRow.id, JobRow.request).where(
                    JobRow.request["robot"].as_string() == robot_id
                )
            ).all()
        return sorted(r.id for r in rows if not (r.request or {}).get("imported"))

    def delete_jobs(self, job_ids: list[str]) -> int:
        """Delete jobs, their log links, folders (figures) and progress records; how many."""
        if not job_ids:
            return 0
        with self.session() as s:
            s.execute(delete(JobLogRow).where(JobLogRow.job_id.in_(job_ids)))
            result = s.execute(delete(JobRow).where(JobRow.id.in_(job_ids)))
        for job_id in job_ids:
            shutil.rmtree(self.job_dir(job_id), ignore_errors=True)
            self.progress_path(job_id).unlink(missing_ok=True)
        return result.rowcount

    def delete_log(self, log_id: str) -> bool:
        """Delete a log's row, and its file unless another row has the same content.

        Jobs that read it must be deleted first (the database refuses dangling links).
        """
        with self.session() as s:
            row = s.get(LogRow, log_id)
            if row is None:
                return False
            sha, suffix = row.sha256, f".{row.format}"
            s.delete(row)
        with self.session() as s:
            same = (LogRow.sha256 == sha, LogRow.format == suffix[1:])
            shared = s.scalar(select(func.count()).where(*same))
        if not shared:
            self.blobs.path(sha, suffix).unlink(missing_ok=True)
        return True

    def delete_robot(self, robot_id: str) -> bool:
        """Delete an uploaded robot's row, and its URDF unless another robot has the same."""
        with self.session() as s:
            row = s.get(RobotRow, robot_id)
            if row is None:
                return False
            sha = row.urdf_sha256
            s.delete(row)
        self.drop_unused_urdf(sha)
        return True

    def drop_unused_urdf(self, sha256: str) -> bool:
        """Remove the stored URDF ``sha256`` if no robot row uses it; whether it was removed."""
        with self.session() as s:
            shared = s.scalar(select(func.count()).where(RobotRow.urdf_sha256 == sha256))
        if shared:
            return False
        self.blobs.path(sha256, ".urdf").unlink(missing_ok=True)
        return True

    def job_counts(self) -> dict[str, int]:
        """Jobs per status."""
        with self.session() as s:
            rows = s.execute(select(JobRow.status, func.count()).group_by(JobRow.status)).all()
        return {status: int(n) for status, n in rows}

    def close(self) -> None:
        self.engine.dispose()
