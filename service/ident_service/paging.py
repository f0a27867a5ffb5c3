"""Cursor paging of the lists (``GET /logs``, ``/estimates``, ``/robots``).

A cursor is opaque to clients: the URL-safe base64 of ``{"list": NAME, "key": KEY}``, the
sort key of the last item of a page. The next page starts after that key, so rows added or
deleted meanwhile shift nothing (unlike ``offset``, kept for compatibility). A cursor of
another list, or one that does not decode, is a 422.
"""

from __future__ import annotations

import base64
import binascii
import datetime as dt
import json
from typing import Annotated, Any

from fastapi import Query
from sqlalchemy import Select, and_, or_

from ident_service.errors import BadRequest

CursorQuery = Annotated[
    str | None,
    Query(
        max_length=512,
        pattern=r"^[A-Za-z0-9_=-]+$",
        description="`next_cursor` of the previous page (same filters); absent: the first page.",
    ),
]
LimitQuery = Annotated[int, Query(ge=1, le=1000, description="Items per page.")]
OffsetQuery = Annotated[
    int,
    Query(ge=0, le=10**9, description="Items to skip (compatibility; prefer `cursor`)."),
]


def encode_cursor(name: str, key: list[Any]) -> str:
    """The cursor of list ``name`` after the item of sort key ``key`` (JSON values)."""
    raw = json.dumps({"list": name, "key": key}, separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def decode_cursor(name: str, cursor: str) -> list[Any]:
    """The sort key in ``cursor``; :class:`BadRequest` if it is not a cursor of list ``name``."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        data = json.loads(raw)
        if data["list"] == name and isinstance(data["key"], list):
            return data["key"]
    except (binascii.Error, ValueError, KeyError, TypeError):
        pass
    raise BadRequest(f"cursor is not a next_cursor of GET /{name}; start again without it")


def check_paging(cursor: str | None, offset: int) -> None:
    """A page is asked by ``cursor`` or by ``offset``, not both (422)."""
    if cursor is not None and offset:
        raise BadRequest("give cursor or offset, not both")


def newest_first(query: Select, table: Any, name: str, cursor: str | None) -> Select:
    """``query`` ordered newest first (``created_at``, then ``id``), after ``cursor``."""
    query = query.order_by(table.created_at.desc(), table.id.desc())
    if cursor is None:
        return query
    key = decode_cursor(name, cursor)
    try:
        created, last_id = dt.datetime.fromisoformat(key[0]), str(key[1])
    except (IndexError, TypeError, ValueError):
        raise BadRequest(f"cursor is not a next_cursor of GET /{name}") from None
    if created.tzinfo is None:
        raise BadRequest(f"cursor is not a next_cursor of GET /{name}")
    return query.where(
        or_(table.created_at < created, and_(table.created_at == created, table.id < last_id))
    )


def time_key(row: Any) -> list[Any]:
    """The sort key of a row listed newest first."""
    return [row.created_at.isoformat(), row.id]


def next_cursor(name: str, rows: list[Any], limit: int, key=time_key) -> str | None:
    """The cursor after a page fetched with one row more than ``limit``; None at the end."""
    if len(rows) <= limit:
        return None
    return encode_cursor(name, key(rows[limit - 1]))
