"""``/logs``: upload CSV or MCAP logs, list them, read one."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Path, Query, Response, UploadFile, status
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from ident.limits import ReadLimits
from ident_service.deps import ApiKeyDep, PrincipalDep, RunnerDep, SettingsDep, StorageDep
from ident_service.errors import NotFound, PayloadTooLarge, UnsupportedMedia
from ident_service.lifecycle import CascadeQuery, delete_jobs_of
from ident_service.location import located
from ident_service.logs_store import detect_format, inspect_staged, safe_display_name, summarize
from ident_service.mapping import log_mapping
from ident_service.ownership import Viewer, may_see, owner_name, same_owner, visible
from ident_service.paging import (
    CursorQuery,
    LimitQuery,
    OffsetQuery,
    check_paging,
    newest_first,
    next_cursor,
)
from ident_service.schemas import (
    COLUMNS_DESCRIPTION,
    ID_PATTERN,
    TOPIC_PATTERN,
    Error,
    LogList,
    LogOut,
)
from ident_service.storage import LogRow, UploadTooLarge
from ident_service.storage.db import new_id

router = APIRouter(prefix="/logs", tags=["logs"], dependencies=[ApiKeyDep])
ERRORS = {
    404: {"model": Error},
    409: {"model": Error},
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
        mapping=dict(row.summary.get("mapping") or {}),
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
    summary="Upload a CSV or MCAP log, or a zip of a rosbag2 folder (multipart field `file`, "
    "optional mapping fields)",
)
def upload_log(
    storage: StorageDep,
    settings: SettingsDep,
    principal: PrincipalDep,
    response: Response,
    file: Annotated[
        UploadFile,
        File(
            description="CSV or MCAP (ROS 2) log, or a zip of a rosbag2 folder as ROS 2 writes "
            "it (metadata.yaml; MCAP or sqlite3 storage, split or not)."
        ),
    ],
    columns: Annotated[str | None, Form(max_length=2048, description=COLUMNS_DESCRIPTION)] = None,
    joint_topic: Annotated[
        str | None, Form(pattern=TOPIC_PATTERN, description="MCAP JointState topic.")
    ] = None,
    wrench_topic: Annotated[
        str | None, Form(pattern=TOPIC_PATTERN, description="MCAP WrenchStamped topic.")
    ] = None,
    time_source: Annotated[
        str | None, Form(pattern="^(header|log)$", description="MCAP stamps: header or log.")
    ] = None,
    wrench: Annotated[
        UploadFile | None,
        File(
            description="The two-file layout: the wrench CSV (t, fx..tz) of the joints CSV in "
            "`file`, each with its own stamps (as `ident identify JOINTS --wrench WRENCH`)."
        ),
    ] = None,
) -> LogOut:
    """The log is inspected and read under the mapping options (the same as the CLI's), which
    it keeps for the estimates that use it. The same bytes uploaded again by the same
    principal (key) are the same log; a new mapping then replaces its own. Another principal's
    upload of them is that principal's own log.

    With ``wrench``, the two CSV files are one log: read as ``ident identify JOINTS --wrench
    WRENCH`` reads them (the wrench interpolated linearly onto the joint stamps, the mapping
    applied), and stored as the one wide CSV of that log (17 significant digits: it reads back
    to the same numbers, so its estimates are those of the pair); the summary names both."""
    words = {"columns": columns, "joint_topic": joint_topic, "wrench_topic": wrench_topic,
             "time_source": time_source}  # fmt: skip
    mapping = log_mapping(None, words)  # 422 on malformed words, before anything is stored
    limits = ReadLimits.from_settings(settings.limits)  # what reading the upload may cost
    try:
        staged = storage.blobs.stage(file.file, limit=settings.max_upload_bytes)
    except UploadTooLarge as exc:
        raise PayloadTooLarge(f"{exc} (IDENT_MAX_UPLOAD_MB)") from None
    filename, pair = file.filename, None
    if wrench is not None:
        staged, pair = merge_pair(storage, settings, staged, file.filename, wrench, mapping)
        filename, mapping = f"{pair['joints']}+{pair['wrench']}", log_mapping(None, {})
    owner = owner_name(principal)
    mine = (LogRow.sha256 == staged.sha256, same_owner(LogRow.owner_key, owner))
    with storage.session() as s:
        existing = s.scalars(select(LogRow).where(*mine)).first()
    if existing is not None:
        storage.blobs.discard(staged)
        response.status_code = status.HTTP_200_OK
        if mapping.words != (existing.summary.get("mapping") or {}):
            path = storage.blobs.path(existing.sha256, f".{existing.format}")
            summary = summarize(path, existing.filename, mapping, limits)
            with storage.session() as s:
                existing = s.get(LogRow, existing.id)
                existing.summary = summary
        return located(response, log_out(existing), "/logs")
    try:
        fmt = detect_format(staged.head)
    except Exception:
        storage.blobs.discard(staged)
        raise
    display = safe_display_name(filename, fmt)
    path, summary = inspect_staged(staged, fmt, display, mapping, limits)
    if pair is not None:
        summary["pair"] = pair
    storage.blobs.commit(dataclasses.replace(staged, path=path), f".{fmt}")
    row = LogRow(
        id=new_id("log"),
        sha256=staged.sha256,
        format=fmt,
        filename=display,
        size=staged.size,
        summary=summary,
        owner_key=owner,
    )
    try:
        with storage.session() as s:
            s.add(row)
    except IntegrityError:  # the same bytes, uploaded at the same time: one row per owner
        with storage.session() as s:
            existing = s.scalars(select(LogRow).where(*mine)).one()
        response.status_code = status.HTTP_200_OK
        return located(response, log_out(existing), "/logs")
    return located(response, log_out(row), "/logs")


def merge_pair(storage, settings, staged, joints_name, wrench: UploadFile, mapping):
    """The staged wide CSV of a joints CSV (``staged``) and its wrench CSV, and what the
    summary says of the pair (both names, the mapping they were read with).

    Raises
    ------
    UnsupportedMedia, PayloadTooLarge, LogError
        On a file that is not CSV, too large, or a pair that does not read as a log (the
        messages name the files as uploaded).
    """
    import os
    import tempfile
    from pathlib import Path as FilePath

    from ident.errors import IdentError
    from ident.ingest import write_log
    from ident_service.logs_store import scrub

    names = (safe_display_name(joints_name, "csv"), safe_display_name(wrench.filename, "csv"))
    files = [staged]
    try:
        try:
            files.append(storage.blobs.stage(wrench.file, limit=settings.max_upload_bytes))
        except UploadTooLarge as exc:
            raise PayloadTooLarge(f"{exc} (IDENT_MAX_UPLOAD_MB)") from None
        for item, name in zip(files, names, strict=True):
            if detect_format(item.head) != "csv":
                raise UnsupportedMedia(f"{name}: the two-file layout is two CSV files")
        for k, item in enumerate(files):  # the readers go by the suffix
            path = item.path.with_suffix(f".{k}.csv")
            os.replace(item.path, path)
            files[k] = dataclasses.replace(item, path=path)
        paths = [item.path for item in files]
        limits = ReadLimits.from_settings(settings.limits)
        try:
            log = mapping.read(tuple(paths), limits=limits)
        except IdentError as exc:
            message = str(exc)
            for path, name in zip(paths, names, strict=True):
                message = scrub(message, FilePath(path), name)
            raise type(exc)(message) from None
        fd, merged = tempfile.mkstemp(dir=storage.blobs.tmp, prefix="pair-", suffix=".csv")
        os.close(fd)
        try:
            write_log(log, merged)
            with open(merged, "rb") as fh:
                out = storage.blobs.stage(fh)
        finally:
            os.unlink(merged)
    finally:
        for item in files:
            storage.blobs.discard(item)
    return out, {"joints": names[0], "wrench": names[1], "mapping": mapping.words}


@router.get("", response_model=LogList, responses=ERRORS, summary="Uploaded logs, newest first")
def list_logs(
    storage: StorageDep,
    principal: PrincipalDep,
    format: Annotated[
        Literal["csv", "mcap", "zip"] | None, Query(description="Only logs of this format.")
    ] = None,
    limit: LimitQuery = 100,
    offset: OffsetQuery = 0,
    cursor: CursorQuery = None,
) -> LogList:
    check_paging(cursor, offset)
    where = [] if format is None else [LogRow.format == format]
    where += visible(principal, LogRow.owner_key)  # a principal's own logs (admins: all)
    page = newest_first(select(LogRow).where(*where), LogRow, "logs", cursor)
    with storage.session() as s:
        total = s.scalar(select(func.count()).select_from(LogRow).where(*where)) or 0
        rows = list(s.scalars(page.offset(offset).limit(limit + 1)))
    return LogList(
        items=[log_out(r) for r in rows[:limit]],
        total=total,
        next_cursor=next_cursor("logs", rows, limit),
    )


def get_log(
    storage, log_id: str, viewer: Viewer, hint: str = "GET /logs lists the uploaded logs"
) -> LogRow:
    """The log ``log_id`` if ``viewer`` sees it; :class:`NotFound` otherwise (another
    owner's log is not found either)."""
    with storage.session() as s:
        row = s.get(LogRow, log_id)
    if row is None or not may_see(viewer, row.owner_key):
        raise NotFound(f"no log {log_id!r}; {hint}")
    return row


@router.get("/{log_id}", response_model=LogOut, responses=ERRORS, summary="One log and its summary")
def read_log(
    storage: StorageDep, principal: PrincipalDep, log_id: Annotated[str, Path(pattern=ID_PATTERN)]
) -> LogOut:
    return log_out(get_log(storage, log_id, principal))


@router.delete(
    "/{log_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    response_class=Response,
    responses={204: {"description": "Deleted, with its stored file."}} | ERRORS,
    summary="Delete a log (409 while estimates use it, unless cascade=true)",
)
def delete_log(
    storage: StorageDep,
    runner: RunnerDep,
    principal: PrincipalDep,
    log_id: Annotated[str, Path(pattern=ID_PATTERN)],
    cascade: CascadeQuery = False,
) -> Response:
    """The estimates that read the log (to fit, or as their held-out log) are deleted with it
    when ``cascade`` is true (queued or running ones cancelled first); otherwise they are
    named in a 409. The stored file goes with the row."""
    get_log(storage, log_id, principal)
    users = storage.jobs_using_log(log_id)
    delete_jobs_of(storage, runner, users, f"log {log_id!r}", cascade)
    storage.delete_log(log_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
