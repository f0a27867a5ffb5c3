"""The web page at ``/`` and the data it needs beyond the API.

The page (``GET /``) and its assets (``GET /web/{name}``: the files of
``ident_service/web/``, nothing else) hold no data, so they answer without the API key: the
user types the key there (:data:`PUBLIC_PATHS`, :data:`PUBLIC_PREFIXES`, made public by
``create_app``). ``GET /web/config.json`` tells the page whether the service asks for a key.

The data routes need the key like every other route:

- ``GET /choices``: the words of ``model`` and ``method`` with their defaults, from the one
  table of options (:data:`ident.identification.options.OPTION`);
- ``GET /examples`` and ``GET /examples/{name}``: the bundled sample logs
  (``ident.robot.datasets_dir() / "logs"``), by the names of that folder's listing only;
- ``GET /logs/{id}/rows``: a stored log's samples in the column order of the websocket's
  ``ready.columns`` for a robot and model, as little-endian float64 rows (the bytes a client
  streams) or JSON.
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Annotated, Any, Literal
from urllib.parse import quote

import numpy as np
from fastapi import APIRouter, Path, Query, Request
from fastapi.responses import FileResponse, JSONResponse, Response
from pydantic import BaseModel, Field, ValidationError

from ident.errors import IdentError
from ident.identification.options import OPTION
from ident.identification.words import DEFAULT_MODEL, FILTER_PATTERN, MODEL_NAMES
from ident.limits import ReadLimits
from ident_service.deps import ApiKeyDep, PrincipalDep, SettingsDep, StorageDep
from ident_service.errors import BadRequest, NotFound
from ident_service.logs_store import scrub
from ident_service.mapping import log_mapping
from ident_service.ownership import may_see
from ident_service.robots import get_robot
from ident_service.schemas import ID_PATTERN, ROBOT_ID_PATTERN, Error
from ident_service.storage import LogRow

WEB_DIR = FilePath(__file__).resolve().parent.parent / "web"
"""The page's files: ``index.html`` and its assets."""
PAGE_PATH = "/"
ASSETS_PATH = "/web"
PUBLIC_PATHS: tuple[str, ...] = (PAGE_PATH,)
"""Paths answered without the key (GET and HEAD of exactly these)."""
PUBLIC_PREFIXES: tuple[str, ...] = (ASSETS_PATH + "/",)
"""Folders of paths answered without the key: the page's assets."""
EXAMPLE_SUFFIXES: tuple[str, ...] = (".csv", ".mcap")
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$"
MEDIA_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
    ".json": "application/json",
    ".csv": "text/csv; charset=utf-8",
    ".mcap": "application/octet-stream",
}
NO_CACHE = {"Cache-Control": "no-cache"}  # revalidated: a new version of the page is seen at once
ERRORS = {404: {"model": Error}, 422: {"model": Error}}

router = APIRouter()


# -- the page and its assets (public) -------------------------------------------------------------


def _listing(folder: FilePath, suffixes: tuple[str, ...] | None = None) -> dict[str, FilePath]:
    """The regular files of ``folder`` by name (optionally only those with ``suffixes``)."""
    if not folder.is_dir():
        return {}
    return {
        p.name: p
        for p in sorted(folder.iterdir())
        if p.is_file() and (suffixes is None or p.suffix.lower() in suffixes)
    }


@router.api_route(PAGE_PATH, methods=["GET", "HEAD"], include_in_schema=False)
def page() -> FileResponse:
    """The single page (``web/index.html``)."""
    return FileResponse(WEB_DIR / "index.html", media_type=MEDIA_TYPES[".html"], headers=NO_CACHE)


@router.get(f"{ASSETS_PATH}/config.json", include_in_schema=False)
def page_config(request: Request) -> JSONResponse:
    """What the page must know before it asks for anything: whether a key is needed."""
    settings = request.app.state.settings
    return JSONResponse({"key_required": settings.keyring is not None}, headers=NO_CACHE)


@router.api_route(ASSETS_PATH + "/{name}", methods=["GET", "HEAD"], include_in_schema=False)
def asset(name: Annotated[str, Path(pattern=NAME_PATTERN)]) -> FileResponse:
    """One file of ``web/``: a name of the folder's listing, never a path."""
    files = _listing(WEB_DIR)
    if name not in files:
        raise NotFound(f"no file {name!r} in the web page's assets")
    path = files[name]
    media = MEDIA_TYPES.get(path.suffix.lower(), "application/octet-stream")
    return FileResponse(path, media_type=media, headers=NO_CACHE)


# -- the choices of the page's selectors ----------------------------------------------------------


class Choice(BaseModel):
    """One option of the one table (:data:`ident.identification.options.OPTION`)."""

    name: str
    default: Any
    choices: list[str] = Field(description="Its words (POST /estimates, ident identify).")
    stream_choices: list[str] = Field(description="Its words on the websocket.")
    help: str


class Choices(BaseModel):
    model: Choice
    method: Choice
    report_every: int = Field(description="The websocket's default of report_every.")


def _choice(name: str) -> Choice:
    option = OPTION[name]
    return Choice(
        name=option.name,
        default=option.default,
        choices=list(option.choices),
        stream_choices=list(option.stream_choices or option.choices),
        help=option.help,
    )


@router.get(
    "/choices",
    response_model=Choices,
    tags=["web"],
    dependencies=[ApiKeyDep],
    summary="The words of model and method with their defaults (the CLI's)",
)
def choices() -> Choices:
    return Choices(
        model=_choice("model"),
        method=_choice("method"),
        report_every=int(OPTION["report_every"].default),
    )


# -- the bundled example logs ---------------------------------------------------------------------


class Example(BaseModel):
    name: str
    format: Literal["csv", "mcap"]
    size: int = Field(description="Bytes.")


class ExampleList(BaseModel):
    items: list[Example]


def examples_dir() -> FilePath:
    """The bundled sample logs (``datasets_dir() / "logs"``)."""
    from ident.robot import datasets_dir

    return datasets_dir() / "logs"


def example_files() -> dict[str, FilePath]:
    """The sample logs by file name (CSV and MCAP files of :func:`examples_dir`)."""
    return _listing(examples_dir(), EXAMPLE_SUFFIXES)


@router.get(
    "/examples",
    response_model=ExampleList,
    tags=["web"],
    dependencies=[ApiKeyDep],
    summary="The bundled example logs (upload one with POST /logs)",
)
def list_examples() -> ExampleList:
    return ExampleList(
        items=[
            Example(name=name, format=path.suffix.lower().lstrip("."), size=path.stat().st_size)
            for name, path in example_files().items()
        ]
    )


@router.get(
    "/examples/{name}",
    response_class=FileResponse,
    tags=["web"],
    dependencies=[ApiKeyDep],
    responses={
        200: {
            "content": {"text/csv": {}, "application/octet-stream": {}},
            "description": "The log's bytes (CSV or MCAP).",
        },
        **ERRORS,
    },
    summary="One bundled example log, by its name in GET /examples",
)
def read_example(name: Annotated[str, Path(pattern=NAME_PATTERN)]) -> FileResponse:
    files = example_files()
    if name not in files:
        raise NotFound(f"no example log {name!r}; GET /examples lists {sorted(files)}")
    path = files[name]
    return FileResponse(path, media_type=MEDIA_TYPES[path.suffix.lower()], filename=name)


# -- a stored log's rows in the stream's order ----------------------------------------------------


def stream_layout(robot, robot_id: str, model: str, filter: str | None):
    """The :class:`~ident_service.streaming.StreamSession` of ``robot`` and ``model``: the
    websocket's own column layout (``columns``, ``uses_ddq``, ``uses_tau``, ``uses_wrench``).

    Raises
    ------
    BadRequest, IdentError
        On words the websocket's configuration refuses.
    """
    from ident_service.streaming import StreamConfig, StreamSession

    words = {"robot": robot_id, "model": model}
    if filter is not None:
        words["filter"] = filter
    try:
        config = StreamConfig.model_validate(words)
    except ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        raise BadRequest(f"{'.'.join(map(str, first['loc']))}: {first['msg']}") from None
    return StreamSession(robot=robot, config=config)


def log_rows(log, session) -> np.ndarray:
    """The samples of ``log`` as the rows of ``session`` (``t, q, dq, [ddq,] [tau,] [wrench]``).

    Raises
    ------
    BadRequest
        When the log lacks a column group the layout needs, or holds a non-finite value.
    """
    parts = [log.t[:, None], log.q, log.dq]
    model = session.config.model
    need = [
        ("ddq", session.uses_ddq, "accelerations (filter none)"),
        ("tau", session.uses_tau, f"joint torques (model {model})"),
        ("wrench", session.uses_wrench, f"a base wrench (model {model})"),
    ]
    for attr, used, what in need:
        if not used:
            continue
        values = getattr(log, attr)
        if values is None or (attr == "wrench" and not log.has_wrench):
            raise BadRequest(f"the log has no {attr}: the stream's rows need {what}")
        parts.append(values)
    rows = np.ascontiguousarray(np.hstack(parts), dtype="<f8")
    if rows.shape[1] != session.width:  # the reader put the wrench on the robot's axes
        raise BadRequest(
            f"the log's samples have {rows.shape[1]} values, the stream's rows "
            f"{session.width} ({','.join(session.columns)})"
        )
    bad = np.argwhere(~np.isfinite(rows))
    if bad.size:
        i, j = bad[0]
        raise BadRequest(
            f"sample {i} column {session.columns[j]} is {rows[i, j]}: a stream takes finite "
            "values only"
        )
    return rows


@router.get(
    "/logs/{log_id}/rows",
    tags=["web"],
    dependencies=[ApiKeyDep],
    response_class=Response,
    responses={
        200: {
            "content": {
                "application/octet-stream": {},
                "application/json": {"schema": {"type": "object"}},
            },
            "description": "Little-endian float64 rows (headers X-Ident-Columns, "
            "X-Ident-Row-Width, X-Ident-Rows, X-Ident-Dt unless one sample), or with format=json "
            "`{columns, row_width, n_rows, dt, rows}`.",
        },
        **ERRORS,
    },
    summary="A stored log's samples in the websocket's column order (ready.columns)",
)
def read_log_rows(
    storage: StorageDep,
    settings: SettingsDep,
    principal: PrincipalDep,
    log_id: Annotated[str, Path(pattern=ID_PATTERN)],
    robot: Annotated[
        str, Query(pattern=ROBOT_ID_PATTERN, description="A robot id from GET /robots.")
    ],
    model: Annotated[
        Literal[MODEL_NAMES], Query(description="The rows' groups, as the stream's model.")
    ] = DEFAULT_MODEL,
    filter: Annotated[
        str | None,
        Query(
            max_length=64,
            pattern=FILTER_PATTERN,
            description="As the stream's filter: an accelerations word (none) adds ddq.",
        ),
    ] = None,
    format: Annotated[Literal["binary", "json"], Query()] = "binary",
) -> Response:
    """The log read as the batch jobs read it (under its upload's mapping, on the robot's
    joints and sensor axes), its samples laid out as the websocket's ``ready.columns`` for the
    same robot, model and filter: the bytes a client sends as binary frames. ``dt`` is the
    log's median step, the stream's ``dt`` that gives the batch pipeline's numbers."""
    with storage.session() as s:
        row = s.get(LogRow, log_id)
    if row is None or not may_see(principal, row.owner_key):
        raise NotFound(f"no log {log_id!r}; GET /logs lists the uploaded logs")
    the_robot = get_robot(storage, robot, principal)
    session = stream_layout(the_robot, robot, model, filter)
    path = storage.blobs.path(row.sha256, f".{row.format}")
    limits = ReadLimits.from_settings(settings.limits)
    try:
        log = log_mapping(row.summary.get("mapping"), {}).read(path, robot=the_robot, limits=limits)
    except IdentError as exc:
        raise type(exc)(scrub(str(exc), path, row.filename)) from None
    rows = log_rows(log, session)
    dt = float(log.dt) if np.isfinite(log.dt) else None  # None: one sample, no step
    if format == "json":
        return JSONResponse(
            {
                "log_id": log_id,
                "robot": robot,
                "model": model,
                "columns": session.columns,
                "row_width": session.width,
                "n_rows": int(rows.shape[0]),
                "dt": dt,
                "rows": rows.tolist(),
            }
        )
    headers = {
        "X-Ident-Columns": ",".join(quote(c, safe="") for c in session.columns),
        "X-Ident-Row-Width": str(session.width),
        "X-Ident-Rows": str(rows.shape[0]),
    }
    if dt is not None:
        headers["X-Ident-Dt"] = repr(dt)
    return Response(rows.tobytes(), media_type="application/octet-stream", headers=headers)
