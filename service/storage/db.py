"""The database and the blob store of one service instance."""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import create_engine, event, select, update
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session, sessionmaker

from service.storage.blobs import BlobStore
from service.storage.tables import Base, JobRow, utcnow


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
    """

    def __init__(self, data_dir: Path, database_url: str) -> None:
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.blobs = BlobStore(self.data_dir / "blobs")
        self.jobs_dir = self.data_dir / "jobs"
        self.jobs_dir.mkdir(exist_ok=True)
        kwargs = {}
        if database_url.startswith("sqlite"):
            kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30}
        self.engine: Engine = create_engine(database_url, **kwargs)
        if database_url.startswith("sqlite"):
            event.listen(self.engine, "connect", _sqlite_pragmas)
        Base.metadata.create_all(self.engine)
        self._sessions = sessionmaker(self.engine, expire_on_commit=False)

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

    def mark_interrupted(self) -> list[str]:
        """Mark every queued or running job as interrupted (start-up after a stop or crash)."""
        with self.session() as s:
            ids = list(s.scalars(select(JobRow.id).where(JobRow.status.in_(("queued", "running")))))
            if ids:
                s.execute(
                    update(JobRow)
                    .where(JobRow.id.in_(ids))
                    .values(
                        status="interrupted",
                        error="the service stopped before the job finished; POST "
                        "/estimates/{id}/rerun runs it again",
                        finished_at=utcnow(),
                    )
                )
        return ids

    def close(self) -> None:
        self.engine.dispose()
