"""Service settings, read from the environment (``IDENT_*``) by pydantic-settings.

``get_settings`` is cached so every request sees the same value; tests override it with
``app.dependency_overrides[get_settings] = lambda: Settings(...)`` or pass settings to
:func:`service.app.create_app` directly.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Configuration of one service instance.

    Attributes
    ----------
    data_dir : Path
        Folder of the stored files and the default SQLite database (``IDENT_DATA_DIR``,
        default ``./ident-data``). Created on start-up.
    database_url : str or None
        SQLAlchemy URL (``IDENT_DATABASE_URL``); default ``sqlite:///<data_dir>/ident.sqlite3``.
    api_key : SecretStr or None
        When set (``IDENT_API_KEY``), every route and the websocket require the header
        ``X-API-Key`` with this value; 401 otherwise.
    max_upload_mb : float
        Largest accepted upload, MiB (``IDENT_MAX_UPLOAD_MB``, default 200).
    workers : int
        Worker processes for estimation jobs (``IDENT_WORKERS``, default 1).
    dask_scheduler : str or None
        ``tcp://host:port`` of a Dask scheduler (``IDENT_DASK_SCHEDULER``): estimation jobs
        run on its workers (which read the stored logs: they must see ``data_dir``) instead
        of the local worker processes. Unset: the local processes.
    """

    model_config = SettingsConfigDict(env_prefix="IDENT_", extra="ignore")

    data_dir: Path = Field(default=Path("ident-data"))
    database_url: str | None = None
    api_key: SecretStr | None = None
    max_upload_mb: float = Field(default=200.0, gt=0)
    workers: int = Field(default=1, ge=1, le=64)
    dask_scheduler: str | None = None

    @field_validator("api_key", "dask_scheduler", mode="before")
    @classmethod
    def _empty_is_none(cls, value):
        return None if value in ("", None) else value

    @field_validator("dask_scheduler")
    @classmethod
    def _scheduler_address(cls, value):
        if value is not None and "://" not in value:
            raise ValueError(f"a Dask scheduler address is tcp://HOST:PORT, got {value!r}")
        return value

    @property
    def max_upload_bytes(self) -> int:
        """The upload limit in bytes."""
        return int(self.max_upload_mb * 1024 * 1024)

    @property
    def resolved_database_url(self) -> str:
        """The database URL, defaulting to SQLite inside :attr:`data_dir`."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir.resolve() / 'ident.sqlite3').as_posix()}"


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings from the environment (cached)."""
    return Settings()
