"""``/logs``: upload CSV or MCAP logs, list them, read one."""

from __future__ import annotations

import dataclasses
from typing import Annotated

from fastapi import APIRouter, File, Path, Query, Response, UploadFile, status
from sqlalchemy import func, select

from service.deps import ApiKeyDep, SettingsDep, StorageDep
from service.errors import NotFound, PayloadTooLarge
from service.logs_store import detect_format, inspect_staged, safe_display_name
from service.schemas import ID_PATTERN, Error, LogList, LogOut
from service.storage import LogRow, UploadTooLarge
from service.storage.db import new_id

router = APIRouter(prefix="/logs", tags=["logs"], dependencies=[ApiKeyDep])
ERRORS = {
    404: {"model": Error},
    413: {"model": Error},
    415: {"model": Error},
    422: {"model": Error},
}


def log_out(row: LogRow) -> LogOut:
    return LogOut(
        id=row.id,
        sha256=row.sha256,
        format=row.format,
        filename=row.filename,
        size=row.size,
        summary=row.summary,
        created_at=row.created_at,
    )


@router.post(
    "",
    response_model=LogOut,
    status_code=status.HTTP_201_CREATED,
    responses={
        **ERRORS,
        200: {"model": LogOut, "description": "The same bytes were uploaded before."},
    },
    summary="Upload a CSV or MCAP log, or a zip of a rosbag2 folder (multipart field `file`)",
)
def upload_log(
    storage: StorageDep,
    settings: SettingsDep,
    response: Response,
    file: Annotated[
        UploadFile,
        File(
            description="CSV or MCAP (ROS 2) log, or a zip of a rosbag2 folder as ROS 2 writes "
            "it (metadata.yaml; MCAP or sqlite3 storage, split or not)."
        ),
    ],
) -> LogOut:
    try:
        staged = storage.blobs.stage(file.file, limit=settings.max_upload_bytes)
    except UploadTooLarge as exc:
        raise PayloadTooLarge(f"{exc} (IDENT_MAX_UPLOAD_MB)") from None
    with storage.session() as s:
        existing = s.scalars(select(LogRow).where(LogRow.sha256 == staged.sha256)).first()
    if existing is not None:
        storage.blobs.discard(staged)
        response.status_code = status.HTTP_200_OK
        return log_out(existing)
    try:
        fmt = detect_format(staged.head)
    except Exception:
        storage.blobs.discard(staged)
        raise
    display = safe_display_name(file.filename, fmt)
    path, summary = inspect_staged(staged, fmt, display)
    storage.blobs.commit(dataclasses.replace(staged, path=path), f".{fmt}")
    row = LogRow(
        id=new_id("log"),
        sha256=staged.sha256,
        format=fmt,
        filename=display,
        size=staged.size,
        summary=summary,
    )
    with storage.session() as s:
        s.add(row)
    return log_out(row)


@router.get("", response_model=LogList, summary="Uploaded logs, newest first")
def list_logs(
    storage: StorageDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> LogList:
    with storage.session() as s:
        total = s.scalar(select(func.count()).select_from(LogRow)) or 0
        rows = list(
            s.scalars(select(LogRow).order_by(LogRow.created_at.desc()).offset(offset).limit(limit))
        )
    return LogList(items=[log_out(r) for r in rows], total=total)


@router.get("/{log_id}", response_model=LogOut, responses=ERRORS, summary="One log and its summary")
def read_log(storage: StorageDep, log_id: Annotated[str, Path(pattern=ID_PATTERN)]) -> LogOut:
    with storage.session() as s:
        row = s.get(LogRow, log_id)
    if row is None:
        raise NotFound(f"no log {log_id!r}; GET /logs lists the uploaded logs")
    return log_out(row)
