"""Service settings, read from the environment (``IDENT_*``) by pydantic-settings.

``get_settings`` is cached so every request sees the same value; tests override it with
``app.dependency_overrides[get_settings] = lambda: Settings(...)`` or pass settings to
:func:`ident_service.app.create_app` directly.

Every bound on the work one request may cause is a field of :class:`Limits` (``settings.limits``),
read from its own ``IDENT_MAX_*`` variable; the service checks each one *before* the work it
bounds; the ingest ones have the names of the library's read limits.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Annotated

from pydantic import Field, PrivateAttr, SecretStr, ValidationInfo, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from ident_service.principals import KeyRing, KeysError, parse_keys_env, read_keys_file

MiB = 1024 * 1024


class Limits(BaseSettings):
    """Bounds on the memory and time of every input, each checked before the work it bounds.

    Attributes
    ----------
    max_chunk_bytes : int
        Largest decompressed MCAP chunk, bytes (``IDENT_MAX_CHUNK_BYTES``, 32 MiB).
    max_decompressed_bytes : int
        Largest total of decompressed bytes in one file, bytes (``IDENT_MAX_DECOMPRESSED_BYTES``,
        16 GiB).
    max_joints : int
        Most joints of an uploaded URDF, fixed ones included (``IDENT_MAX_JOINTS``, 256), checked
        before the URDF parser sees the file.
    max_columns : int
        Most columns of a CSV log (``IDENT_MAX_COLUMNS``, 4096).
    max_line_bytes : int
        Longest CSV header line, bytes (``IDENT_MAX_LINE_BYTES``, 1 MiB).

    These five are the fields of the same names of the ingest library's read limits, which
    its readers take as an argument; the service passes its values.
    max_request_rows : int
        Most rows of a table one request makes or sends: the feedforward table out, a table
        trajectory in (``IDENT_MAX_REQUEST_ROWS``, 200 000).
    max_frame_rows : int
        Most samples in one websocket frame (``IDENT_MAX_FRAME_ROWS``, 100 000).
    max_frame_bytes : int
        Largest binary websocket frame, bytes (``IDENT_MAX_FRAME_BYTES``, 8 MiB: 100 000 rows of
        10 values): refused before it is decoded (close code 1009).
    max_text_frame_bytes : int
        Largest JSON (text) websocket frame, bytes (``IDENT_MAX_TEXT_FRAME_BYTES``, 1 MiB):
        JSON decoding holds the interpreter lock, so this bounds how long one frame can delay
        other requests (0.3 s measured on a loaded 2-core machine); send volume as binary frames.
    max_json_depth : int
        Deepest nesting of a JSON websocket message or request body (``IDENT_MAX_JSON_DEPTH``,
        32).
    max_json_members : int
        Most object members (``"key": value`` pairs, all objects together) of a JSON body or
        websocket message (``IDENT_MAX_JSON_MEMBERS``, 100 000), counted on the raw text
        before it is decoded: a dictionary of 1.8 million keys in ``known`` held the event
        loop for seconds. A request names at most a few thousand (a 256-joint robot's
        ``known`` parameters); tables are arrays, which have no members.
    max_json_body_bytes : int
        Largest JSON request body, bytes (``IDENT_MAX_JSON_BODY_BYTES``, 32 MiB); uploads
        (multipart) have ``IDENT_MAX_UPLOAD_MB``.
    max_estimate_bytes : int
        Largest estimate JSON that ``POST /estimates/import`` stores, bytes
        (``IDENT_MAX_ESTIMATE_BYTES``, 8 MiB; the bundled Panda log's estimate is 100 kB, with
        the recursive path of ``--method rls`` 1.5 MB): the listings answer estimates whole.
    max_streams : int
        Most streaming websockets open at once (``IDENT_MAX_STREAMS``, 64); one more is closed
        with 1013 (try again later). Each holds its estimator's covariance, at most a few MB.
    max_stream_joints : int
        Most joints of a streamed robot (``IDENT_MAX_STREAM_JOINTS``, 64; a two-armed robot
        with hands has about 60): a stream's cost per sample grows with the square of its
        parameters (a 256-joint chain has 1281, a covariance of 13 MB, and takes 9 s to set
        up); larger robots are identified by jobs, in worker processes (close 4400 naming the
        limit).
    max_job_seconds : float
        Longest an estimation job may run, s (``IDENT_MAX_JOB_SECONDS``, 3600); past it the
        worker is stopped and the job fails with ``JobTimeout``.
    max_error_chars : int
        Longest ``detail`` of an error answer, characters (``IDENT_MAX_ERROR_CHARS``, 300):
        echoed input is cut to this.
    """

    model_config = SettingsConfigDict(env_prefix="IDENT_", extra="ignore", frozen=True)

    max_chunk_bytes: int = Field(default=32 * MiB, ge=1)
    max_decompressed_bytes: int = Field(default=16 * 1024 * MiB, ge=1)
    max_joints: int = Field(default=256, ge=1)
    max_columns: int = Field(default=4096, ge=2)
    max_line_bytes: int = Field(default=1 * MiB, ge=64)
    max_request_rows: int = Field(default=200_000, ge=2)
    max_frame_rows: int = Field(default=100_000, ge=1)
    max_frame_bytes: int = Field(default=8 * MiB, ge=1024)
    max_text_frame_bytes: int = Field(default=1 * MiB, ge=1024)
    max_json_depth: int = Field(default=32, ge=4, le=1000)
    max_json_members: int = Field(default=100_000, ge=100)
    max_json_body_bytes: int = Field(default=32 * MiB, ge=1024)
    max_estimate_bytes: int = Field(default=8 * MiB, ge=1024)
    max_streams: int = Field(default=64, ge=1)
    max_stream_joints: int = Field(default=64, ge=1)
    max_job_seconds: float = Field(default=3600.0, gt=0)
    max_error_chars: int = Field(default=300, ge=80)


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
        ``X-API-Key`` with this value; 401 otherwise (but for the public paths below). It is
        the admin key named ``default``.
    api_keys_file : Path or None
        A keys file (``IDENT_API_KEYS_FILE``, YAML or JSON): a list of ``{name, key, admin}``,
        a key in clear or as ``sha256:<hex>`` (:mod:`ident_service.principals`). Read and
        checked when the settings are made: a malformed file is a settings error.
    api_keys : SecretStr or None
        More keys (``IDENT_API_KEYS``): comma-separated ``name:key`` pairs, not admins.
        With any key set, each request's key names its principal, which owns what it
        creates and sees only that (admins see all).
    public_health : bool
        ``GET /health`` answers without the key (``IDENT_PUBLIC_HEALTH``, default on: a load
        balancer's or container's health check has no key).
    public_docs : bool
        ``/docs``, its assets and ``/openapi.json`` answer without the key
        (``IDENT_PUBLIC_DOCS``, default on; the API's description is not a secret, its data is).
    cors_origins : list of str
        Origins a browser app may call the API from (``IDENT_CORS_ORIGINS``, comma-separated or
        a JSON list; ``*`` for any; default none: same origin only). Preflight ``OPTIONS``
        requests of these origins are answered without the key (browsers send none).
    max_upload_mb : float
        Largest accepted upload, MiB (``IDENT_MAX_UPLOAD_MB``, default 200).
    shutdown_timeout_s : float
        At SIGTERM/SIGINT, seconds requests in flight get to finish (``IDENT_SHUTDOWN_TIMEOUT_S``,
        default 10; streams are closed with 1001 first): the server stops within about this.
    header_timeout_s : float
        Seconds a client has to send a request's line and headers, from the connection's
        start or their first byte (``IDENT_HEADER_TIMEOUT_S``, default 10); then 408 and the
        connection closed, without the 408 when nothing came (:mod:`ident_service.protocol`).
    body_timeout_s : float
        Seconds a client may pause while sending a request's body (``IDENT_BODY_TIMEOUT_S``,
        default 30; a slow but steady upload is never cut); then 408 and the connection closed.
    workers : int
        Worker processes for estimation jobs (``IDENT_WORKERS``, default 1).
    dask_scheduler : str or None
        ``tcp://host:port`` of a Dask scheduler (``IDENT_DASK_SCHEDULER``): estimation jobs
        run on its workers (which read the stored logs: they must see ``data_dir``) instead
        of the local worker processes. Unset: the local processes.
    heartbeat_s : float
        Seconds between two heartbeats of this process on the jobs it owns
        (``IDENT_HEARTBEAT_S``, default 2); a job whose owner has not beaten for
        ``stale_after_s`` (``IDENT_STALE_AFTER_S``, default 30) is taken as orphaned.
    limits : Limits
        Bounds on every input (the ``IDENT_MAX_*`` variables).
    test_hooks : bool
        Test-only (``IDENT_TEST_HOOKS``, default off): lets a job's ``options`` carry
        ``test_hook`` (``"exit"``, ``"sleep:SECONDS"`` or ``"wait:PATH"``) to crash its
        worker or stall it for a time or until the file ``PATH`` exists.
    """

    model_config = SettingsConfigDict(env_prefix="IDENT_", extra="ignore")

    data_dir: Path = Field(default=Path("ident-data"))
    database_url: str | None = None
    api_key: SecretStr | None = None
    api_keys_file: Path | None = None
    api_keys: SecretStr | None = Field(default=None, validate_default=True)
    public_health: bool = True
    public_docs: bool = True
    cors_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    max_upload_mb: float = Field(default=200.0, gt=0)
    shutdown_timeout_s: float = Field(default=10.0, gt=0, le=600)
    header_timeout_s: float = Field(default=10.0, gt=0, le=3600)
    body_timeout_s: float = Field(default=30.0, gt=0, le=3600)
    workers: int = Field(default=1, ge=1, le=64)
    dask_scheduler: str | None = None
    heartbeat_s: float = Field(default=2.0, gt=0, le=60)
    stale_after_s: float = Field(default=30.0, gt=0)
    limits: Limits = Field(default_factory=Limits)
    test_hooks: bool = False
    _keyring: KeyRing | None = PrivateAttr(default=None)

    @field_validator("api_key", "api_keys_file", "api_keys", "dask_scheduler", mode="before")
    @classmethod
    def _empty_is_none(cls, value):
        return None if value in ("", None) else value

    @field_validator("api_keys_file")
    @classmethod
    def _keys_file_reads(cls, value):
        if value is not None:
            try:
                read_keys_file(value)
            except KeysError as exc:
                raise ValueError(str(exc)) from None
        return value

    @field_validator("api_keys")
    @classmethod
    def _keys_are_unique(cls, value, info: ValidationInfo):
        """The pairs parse, and no two keys of all three sources share a name or a key."""
        if "api_key" not in info.data or "api_keys_file" not in info.data:
            return value  # an earlier field is invalid: its own error says so
        try:
            _keyring_of(info.data.get("api_key"), info.data.get("api_keys_file"), value)
        except KeysError as exc:
            raise ValueError(str(exc)) from None
        return value

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _origin_list(cls, value):
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                return json.loads(text)
            return [part.strip() for part in text.split(",") if part.strip()]
        return value

    @field_validator("dask_scheduler")
    @classmethod
    def _scheduler_address(cls, value):
        if value is not None and "://" not in value:
            raise ValueError(f"a Dask scheduler address is tcp://HOST:PORT, got {value!r}")
        return value

    @property
    def keyring(self) -> KeyRing | None:
        """The service's keys (:mod:`ident_service.principals`); None: no key, an open
        service."""
        if self._keyring is None:
            self._keyring = _keyring_of(self.api_key, self.api_keys_file, self.api_keys)
        return self._keyring or None

    @property
    def max_upload_bytes(self) -> int:
        """The upload limit in bytes."""
        return int(self.max_upload_mb * MiB)

    @property
    def resolved_database_url(self) -> str:
        """The database URL, defaulting to SQLite inside :attr:`data_dir`."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir.resolve() / 'ident.sqlite3').as_posix()}"


def _keyring_of(
    api_key: SecretStr | None, keys_file: Path | None, api_keys: SecretStr | None
) -> KeyRing:
    """The ring of the three key settings (empty when none is set); raises KeysError."""
    return KeyRing.build(
        single=api_key.get_secret_value() if api_key is not None else None,
        file_entries=read_keys_file(keys_file) if keys_file is not None else (),
        env_entries=parse_keys_env(api_keys.get_secret_value()) if api_keys is not None else (),
    )


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings from the environment (cached)."""
    return Settings()
