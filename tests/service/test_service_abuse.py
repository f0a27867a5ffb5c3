"""Inputs meant to hurt, through the app in-process: each gets a short JSON 4xx/5xx or a close
code with a reason, and a valid input beside it still works (positive controls)."""

from __future__ import annotations

import errno
import json
import logging
import os
import re
import tempfile
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from ident.baseparams import base_parameters
from ident.estimation.estimate import Estimate
from ident.robot import datasets_dir, planar3
from ident_service.app import create_app
from ident_service.owner import Owner, this_process
from ident_service.redact import install_log_redaction
from ident_service.settings import Limits, Settings
from tests.service.logdata import exciting_log, write_exciting_log

CONFIG = {"type": "config", "robot": "planar3", "method": "rls", "report_every": 10**6}
RPR = (datasets_dir() / "robots" / "rpr.urdf").read_text()


def stored_files(settings):
    return sorted(p for p in settings.data_dir.rglob("*") if p.is_file() and "blobs" in p.parts)


def tmp_files(settings):
    return [p for p in (settings.data_dir / "tmp").rglob("*") if p.is_file()]


# -- storage errors -----------------------------------------------------------------------------
def test_disk_full_is_507_and_leaves_nothing(client, settings, tmp_path, monkeypatch):
    csv = write_exciting_log(tmp_path / "x.csv", duration=0.3).read_bytes()

    def full(_fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)  # the blob writer's flush to disk fails
    r = client.post("/logs", files={"file": ("x.csv", csv)})
    assert r.status_code == 507, r.text  # before: a plain-text 500
    assert r.json() == {
        "detail": "the server's storage is full; try again later",
        "error": "InsufficientStorage",
    }
    assert stored_files(settings) == [] and tmp_files(settings) == []
    monkeypatch.undo()
    assert client.post("/logs", files={"file": ("x.csv", csv)}).status_code == 201  # control


@pytest.mark.parametrize("code", [errno.EACCES, errno.EROFS])
def test_unwritable_data_dir_is_503(client, settings, tmp_path, monkeypatch, code):
    def denied(*_args, **_kwargs):
        raise OSError(code, os.strerror(code), str(settings.data_dir / "tmp"))

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    r = client.post("/logs", files={"file": ("x.csv", b"t,q\n0,1\n")})
    assert r.status_code == 503 and r.json()["error"] == "StorageUnavailable"
    assert str(settings.data_dir) not in r.text
    r = client.post("/robots", files={"file": ("r.urdf", RPR.encode())})
    assert r.status_code == 503 and r.json()["error"] == "StorageUnavailable"


# -- leaks ----------------------------------------------------------------------------------------
def test_a_long_csv_header_is_refused_with_a_short_body(client, settings):
    header = "t," + ",".join(f"col{i}" for i in range(20_000))  # ~170 kB on one line
    r = client.post("/logs", files={"file": ("wide.csv", f"{header}\n0,1\n".encode())})
    assert r.status_code == 422
    assert len(r.json()["detail"]) <= settings.limits.max_error_chars  # before: all of it echoed


def test_a_urdf_parse_error_names_no_server_path(client, settings):
    bad = b"<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
    bad += b"<child link='b'/></joint></robot>"
    r = client.post("/robots", files={"file": ("mine.urdf", bad)})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert str(settings.data_dir) not in detail and "/tmp" not in detail and ".part" not in detail
    assert "mine.urdf" in detail


def test_the_api_key_never_reaches_the_access_log(caplog):
    install_log_redaction()
    access = logging.getLogger("uvicorn.access")
    with (
        caplog.at_level(logging.INFO, logger="uvicorn.access"),
        caplog.at_level(logging.INFO, logger="uvicorn.error"),
    ):
        # the call uvicorn's access logger makes, with the full path and query string
        access.info(
            '%s - "%s %s HTTP/%s" %d',
            "127.0.0.1:5",
            "GET",
            "/health?api_key=s3cr3t&x=1",
            "1.1",
            200,
        )
        logging.getLogger("uvicorn.error").info(
            '%s - "WebSocket %s" [accepted]', "127.0.0.1:5", "/stream/identify?api_key=s3cr3t"
        )
    assert "s3cr3t" not in caplog.text and caplog.text.count("api_key=***") == 2


def test_files_of_a_crashed_process_do_not_survive_a_restart(tmp_path):
    settings = Settings(data_dir=tmp_path / "data")
    me = this_process()
    dead = Owner(me.host, me.namespace, me.pid, me.start_ms - 60_000, "dead")  # a former PID
    alive = Owner(me.host, me.namespace, me.pid, me.start_ms, "other")  # a live process
    for owner in (dead, alive):
        folder = settings.data_dir / "tmp" / owner.id
        folder.mkdir(parents=True)
        (folder / "upload-abc.mcap").write_bytes(b"being inspected at the crash")
    (settings.data_dir / "tmp" / "upload-old.part").write_bytes(b"old layout")
    with TestClient(create_app(settings)):
        left = sorted(p.parent.name for p in tmp_files(settings))
    assert left == [alive.id]  # before: the renamed .mcap of a crashed inspection stayed


# -- validation ----------------------------------------------------------------------------------
def _with_link(mass: str, inertia: str) -> bytes:
    # the first <inertial> of rpr.urdf replaced
    text = re.sub(r'<mass value="[^"]+"', f'<mass value="{mass}"', RPR, count=1)
    text = re.sub(r"<inertia [^>]+/>", inertia, text, count=1)
    return text.encode()


DIAG = '<inertia ixx="{}" iyy="{}" izz="{}" ixy="0" ixz="0" iyz="0"/>'


@pytest.mark.parametrize(
    ("urdf", "message"),
    [
        (_with_link("-1.0", DIAG.format(0.1, 0.1, 0.1)), "mass must be > 0"),
        (_with_link("nan", DIAG.format(0.1, 0.1, 0.1)), "finite"),
        (_with_link("1.0", DIAG.format(0.1, 0.1, "inf")), "finite"),
        (_with_link("1.0", DIAG.format(-0.1, 0.1, 0.1)), "positive semidefinite"),
        (_with_link("1.0", DIAG.format(0.1, 0.1, 0.3)), "triangle inequality"),
        ((datasets_dir() / "robots" / "puma560.urdf").read_bytes(), "triangle inequality"),
    ],
)
def test_non_physical_inertials_are_422(client, settings, urdf, message):
    r = client.post("/robots", files={"file": ("bad.urdf", urdf)})
    assert r.status_code == 422, r.text  # before: 201 and nonsense nominal values
    assert message in r.json()["detail"] and "not physical" in r.json()["detail"]
    assert not list((settings.data_dir / "blobs").rglob("*.urdf"))


def test_a_physical_edge_case_is_accepted(client):
    # a thin rod (one moment ~0: the triangle inequality holds with equality): physical
    r = client.post(
        "/robots", files={"file": ("ok.urdf", _with_link("2.0", DIAG.format(0.5, 0.5, 1e-12)))}
    )
    assert r.status_code == 201, r.text


@pytest.fixture
def estimate_id(client):
    robot = planar3()
    bp = base_parameters(robot)
    estimate = Estimate(
        robot="planar3", robot_name="planar3", joint_names=robot.joint_names,
        axes=robot.sensor.axes, model="wrench", names=[f"beta{j + 1}" for j in range(bp.n_base)],
        expressions=bp.names, values=bp.values(robot.nominal), std=np.zeros(bp.n_base),
        covariance=None, method="true", known=dict(robot.known), base_matrix=bp.matrix,
    )  # fmt: skip
    r = client.post("/estimates/import", files={"file": ("e.json", estimate.to_json())})
    return r.json()["id"]


def test_a_table_trajectory_without_rate_obeys_the_row_cap(tmp_path):
    settings = Settings(data_dir=tmp_path / "data", limits=Limits(max_request_rows=5000))
    with TestClient(create_app(settings)) as client:
        job = estimate_id.__wrapped__(client)
        t = np.arange(5001) * 1e-3
        q = np.column_stack([np.sin(t), np.cos(t), t]).tolist()
        body = {"trajectory": {"kind": "table", "t": t.tolist(), "q": q}, "format": "csv"}
        t0 = time.perf_counter()
        r = client.post(f"/estimates/{job}/feedforward", json=body)
        assert r.status_code == 422 and "IDENT_MAX_REQUEST_ROWS" in r.json()["detail"]
        assert time.perf_counter() - t0 < 5  # refused before any table is made
        body["trajectory"] = {"kind": "table", "t": t[:5000].tolist(), "q": q[:5000]}
        r = client.post(f"/estimates/{job}/feedforward", json=body)  # positive control
        assert r.status_code == 200 and r.text.count("\n") == 5001


def test_json_bodies_over_the_limits(tmp_path):
    settings = Settings(data_dir=tmp_path / "data", limits=Limits(max_json_body_bytes=4096))
    with TestClient(create_app(settings)) as client:
        deep = '{"log_ids": ' + "[" * 2000 + "]" * 2000 + ', "robot": "planar3"}'
        r = client.post("/estimates", content=deep, headers={"content-type": "application/json"})
        assert r.status_code == 422 and "nested" in r.json()["detail"]  # before: RecursionError
        big = json.dumps({"log_ids": ["log-0123456789abcdef"] * 300, "robot": "planar3"})
        r = client.post("/estimates", content=big, headers={"content-type": "application/json"})
        assert r.status_code == 413 and r.json()["error"] == "PayloadTooLarge"
        r = client.post(
            "/estimates", json={"log_ids": ["log-0123456789abcdef"], "robot": "planar3"}
        )
        assert r.status_code == 404  # positive control: decoded, validated, the log is unknown


def test_unknown_routes_and_methods_answer_in_the_error_format(client):
    r = client.get("/no/such/route")
    assert r.status_code == 404 and r.json()["error"] == "NotFound"
    r = client.delete("/health")
    assert r.status_code == 405 and r.json()["error"] == "MethodNotAllowed"


# -- websocket ------------------------------------------------------------------------------------
def _closed(ws):
    error = ws.receive_json()
    with pytest.raises(WebSocketDisconnect) as exc:
        ws.receive_json()
    return error, exc.value.code, exc.value.reason


@pytest.mark.parametrize(
    ("send", "code", "text"),
    [
        (lambda ws: ws.send_bytes(b""), 1007, "empty frame"),
        (lambda ws: ws.send_text(""), 1007, "empty frame"),
        (lambda ws: ws.send_json({"type": "samples", "rows": []}), 1007, "at least one row"),
        (lambda ws: ws.send_json({"type": "samples", "t": [], "q": [], "dq": [], "wrench": []}),
         1007, "at least one row"),
        (lambda ws: ws.send_text("[" * 5000 + "]" * 5000), 1007, "nested"),
        (lambda ws: ws.send_text('{"type": "samples", "rows": ' + "[" * 40 + "]" * 40 + "}"),
         1007, "nested"),
        (lambda ws: ws.send_bytes(b"\x00" * (8 * 10 * 2001)), 1009, "rows per batch"),
        (lambda ws: ws.send_text(json.dumps({"type": "samples", "rows": [[0.0] * 10] * 2001})),
         1009, "rows per batch"),
        (lambda ws: ws.send_bytes(b"\x00" * 200_080), 1009, "IDENT_MAX_FRAME_BYTES"),
        (lambda ws: ws.send_text(" " * 150_001), 1009, "IDENT_MAX_TEXT_FRAME_BYTES"),
    ],
)  # fmt: skip
def test_degenerate_frames_close_with_a_code_and_a_reason(tmp_path, caplog, send, code, text):
    limits = Limits(max_frame_rows=2000, max_frame_bytes=200_000, max_text_frame_bytes=150_000)
    settings = Settings(data_dir=tmp_path / "data", limits=limits)
    with (
        TestClient(create_app(settings)) as client,
        client.websocket_connect("/stream/identify") as ws,
    ):
        ws.send_json(CONFIG)
        ws.receive_json()
        send(ws)
        error, got, reason = _closed(ws)
    assert got == code and error["code"] == code and text in error["detail"] and reason
    assert "Traceback" not in caplog.text  # before: 1011 and a traceback in the server log


def test_a_filter_that_never_settles_closes_with_a_reason(client, caplog):
    log = exciting_log(duration=0.05)
    rows = np.column_stack([log.t, log.q, log.dq, log.wrench])
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json({**CONFIG, "filter": "first:1e-320"})
        ws.receive_json()
        ws.send_bytes(rows.astype("<f8").tobytes())
        error, code, reason = _closed(ws)
    assert code == 1007 and "never settles" in error["detail"] and reason
    assert "Traceback" not in caplog.text
