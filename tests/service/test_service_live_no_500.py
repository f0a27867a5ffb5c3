"""No 500 for any input, and an unexpected error never costs the connection (issue 22, item 3),
against a real ``ident serve`` (uvicorn) on loopback.

Before: a 5000-digit integer or a 100 000-deep array in a ``POST /robots`` form field
(``sensor``, ``gravity``), or in an estimate sent to ``POST /estimates/import``, was a 500
(``ValueError`` of ``int()``, ``RecursionError``), and uvicorn then closed the connection: with
the request's file not read yet, the client got a TCP reset instead of the 500. A 5000-digit
integer in a websocket configuration closed it with 1011 "internal error"; an estimate import
of strings for values, ragged covariances or a list for ``known`` raised deep in numpy; a
``"nan"`` string for RLS's ``forgetting`` was a 1011. In a JSON body the integer was a 400.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path

import httpx
import pytest
import uvicorn
from fastapi import FastAPI
from websockets.sync.client import connect

from ident.robot import datasets_dir
from ident_service.app import create_app
from ident_service.settings import Settings
from tests.service.conftest import LiveServer, free_port
from tests.service.raw_http import read_response

API_KEY = "no-500-key-0123456789"
HEADERS = {"X-API-Key": API_KEY}
HUGE_INT = "9" * 5000  # over Python's 4300-digit limit of int() on a string
DEEP = "[" * 100_000 + "]" * 100_000


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> LiveServer:
    data = tmp_path_factory.mktemp("no500") / "data"
    live = LiveServer(data, {"IDENT_API_KEY": API_KEY}).start()
    yield live
    live.stop()


def exchange(server: LiveServer, method: str, path: str, **kwargs) -> httpx.Response:
    """One request, then GET /health on the same connection (it must still be open)."""
    with httpx.Client(base_url=server.url, headers=HEADERS, timeout=60.0) as client:
        response = client.request(method, path, **kwargs)
        assert client.get("/health").status_code == 200, "the connection or the server is gone"
    assert server.proc.poll() is None
    return response


def an_estimate(server: LiveServer) -> dict:
    """The estimate of a real job on the bundled planar3 log (its JSON form)."""
    with httpx.Client(base_url=server.url, headers=HEADERS, timeout=60.0) as client:
        log = datasets_dir() / "logs" / "planar3_excitation.csv"
        r = client.post("/logs", files={"file": (log.name, log.read_bytes())})
        assert r.status_code in (200, 201), r.text
        r = client.post("/estimates", json={"robot": "planar3", "log_ids": [r.json()["id"]]})
        assert r.status_code == 202, r.text
        job = r.json()["id"]
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            body = client.get(f"/estimates/{job}").json()
            if body["status"] in ("done", "failed"):
                break
            time.sleep(0.2)
        assert body["status"] == "done", body
        return {"format": "ident.estimate/1", **body["estimate"]}


@pytest.mark.parametrize(
    "field, value, says",
    [
        ("sensor", f'{{"xyz": [{HUGE_INT}, 0, 0]}}', "an integer of over 4300 digits"),
        ("sensor", f'{{"sign": {HUGE_INT}}}', "an integer of over 4300 digits"),
        ("gravity", f"[{HUGE_INT}, 0, 0]", "an integer of over 4300 digits"),
        ("sensor", DEEP, "nested 100000 deep"),
        ("gravity", DEEP, "nested 100000 deep"),
    ],
)
def test_robot_form_fields_are_422(server, field, value, says):
    urdf = (datasets_dir() / "robots" / "rpr.urdf").read_bytes()
    r = exchange(server, "POST", "/robots", files={"file": ("rpr.urdf", urdf)}, data={field: value})
    assert r.status_code == 422, r.text
    assert r.json()["error"] == "ValidationError" and says in r.json()["detail"]
    assert f"{field} must be JSON" in r.json()["detail"]


def test_a_huge_integer_in_a_json_body_is_a_422(server):
    body = b'{"robot": "planar3", "log_ids": ["log-0000000000000000"], "options": {"a": %s}}'
    r = exchange(
        server,
        "POST",
        "/estimates",
        content=body % HUGE_INT.encode(),
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 422, r.text  # was 400 "There was an error parsing the body"


def test_estimate_imports_are_checked_field_by_field(server):
    good = an_estimate(server)

    def sent(document) -> httpx.Response:
        text = document if isinstance(document, str) else json.dumps(document)
        return exchange(server, "POST", "/estimates/import", files={"file": ("e.json", text)})

    q = len(good["names"])
    broken = {
        "values of strings": ({"values": ["a"] * q}, "'values' must be a list of numbers"),
        "a ragged covariance": ({"covariance": [[1.0, 2.0], [3.0]]}, "rows of different"),
        "a covariance of the wrong shape": ({"covariance": [[0.0] * q] * (q - 1)}, "shape"),
        "known as a list": ({"known": [1, 2]}, "'known' must map"),
        "known as null": ({"known": None}, "'known' must map"),
        "a negative std": ({"std": [-1.0] * q}, "'std' must not be negative"),
        "values too short": ({"values": good["values"][:-1]}, f"the estimate names {q}"),
        "options as text": ({"options": "x"}, "'options' must be an object"),
        "a path of the wrong width": ({"path": {"t": [0.0], "values": [[1.0]]}}, "'path.values'"),
        "a robot that is a number": ({"robot": 7}, "'robot' must be a string"),
    }
    for name, (change, says) in broken.items():
        r = sent({**good, **change})
        assert r.status_code == 422, (name, r.text)
        assert says in r.json()["detail"], (name, r.json()["detail"])
    for text, says in [
        ("[]", "a JSON object, got list"),
        ('"/etc/hostname"', "a JSON object, got str"),  # text was once taken for a path
        (DEEP, "nested 100000 deep"),
        (f'{{"format": "ident.estimate/1", "robot": {HUGE_INT}}}', "over 4300 digits"),
    ]:
        r = sent(text)
        assert r.status_code == 422 and says in r.json()["detail"], (text[:40], r.text)
    too_big = {**good, "diagnostics": {"pad": "x" * (9 * 2**20)}}
    r = sent(too_big)
    assert r.status_code == 413 and "IDENT_MAX_ESTIMATE_BYTES" in r.json()["detail"], r.text
    # positive control: the estimate as the job made it is stored, values intact
    r = sent(good)
    assert r.status_code == 201, r.text
    assert r.json()["estimate"]["values"] == good["values"]


def stream_closes(server: LiveServer, config: dict | str, samples: int = 0) -> tuple[int, str]:
    """The close code and reason of a stream with ``config`` (and ``samples`` rows sent)."""
    import numpy as np

    url = f"{server.ws_url}/stream/identify?api_key={API_KEY}"
    with connect(url) as ws:
        ws.send(config if isinstance(config, str) else json.dumps(config))
        first = json.loads(ws.recv(timeout=30))
        if first["type"] == "ready" and samples:
            t = np.arange(samples) * 1e-3
            rows = np.column_stack([t] + [np.sin((i + 1) * t) for i in range(9)])
            ws.send(json.dumps({"type": "samples", "rows": rows.tolist()}))
            ws.send(json.dumps({"type": "end"}))
        try:
            while True:
                ws.recv(timeout=30)
        except Exception:
            pass
        return ws.close_code, ws.close_reason


@pytest.mark.parametrize(
    "config, code, says",
    [
        (f'{{"type": "config", "robot": "planar3", "report_every": {HUGE_INT}}}', 1007, "4300"),
        (f'{{"type": "config", "robot": "planar3", "known": {{"a": {HUGE_INT}}}}}', 1007, "4300"),
        ({"type": "config", "robot": "planar3", "method": "rls", "options": {"forgetting": "nan"}},
         1007, "forgetting must be a number"),
        ({"type": "config", "robot": "planar3", "method": "rls", "options": {"noise_var": "x"}},
         1007, "noise_var must be numbers"),
        ({"type": "config", "robot": "planar3", "method": "rls",
          "options": {"initial_covariance": 0}}, 1007, "positive definite"),
        ({"type": "config", "robot": "planar3", "method": "kalman",
          "options": {"process_noise": "q"}}, 1007, "process_noise must be numbers"),
    ],
)  # fmt: skip
def test_stream_configs_close_with_a_protocol_code(server, config, code, says):
    closed, reason = stream_closes(server, config, samples=4000)
    assert closed == code and says in reason, (closed, reason)
    assert httpx.get(f"{server.url}/health", headers=HEADERS).status_code == 200


def test_stream_positive_control_ends_normally(server):
    config = {"type": "config", "robot": "planar3", "method": "rls", "options": {"forgetting": 1}}
    assert stream_closes(server, config, samples=4000)[0] == 1000


# -- an unexpected exception: a 500 that keeps the connection ---------------------------------


def _raw_exchange(port: int, requests: list[bytes]) -> list[bytes]:
    """Send ``requests`` one after the other on one TCP connection; the raw responses."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        answers = []
        for request in requests:
            sock.sendall(request)
            answers.append(read_response(sock))
    return answers


@pytest.fixture
def buggy_server(tmp_path: Path):
    """The app with one route that raises, under a real uvicorn in a thread."""
    app: FastAPI = create_app(Settings(data_dir=tmp_path / "data", workers=1))

    @app.api_route("/test/bug", methods=["GET", "POST"])
    def bug() -> None:
        raise RuntimeError("a bug in a route")

    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="error"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.started
    yield port
    server.should_exit = True
    thread.join(timeout=30)


def test_an_unexpected_error_is_a_500_and_the_connection_stays_open(buggy_server, caplog):
    get = b"GET /test/bug HTTP/1.1\r\nHost: x\r\n\r\n"
    health = b"GET /health HTTP/1.1\r\nHost: x\r\n\r\n"
    body = b"x" * 300_000  # a body the route never reads: a close would reset the 500 itself
    post = b"POST /test/bug HTTP/1.1\r\nHost: x\r\nContent-Length: %d\r\n\r\n%s" % (
        len(body),
        body,
    )
    with caplog.at_level("ERROR", logger="service"):
        answers = _raw_exchange(buggy_server, [get, health, post, health])
    statuses = [a.split(b"\r\n", 1)[0] for a in answers]
    assert statuses == [b"HTTP/1.1 500 Internal Server Error", b"HTTP/1.1 200 OK"] * 2, statuses
    error = json.loads(answers[0].partition(b"\r\n\r\n")[2])
    assert error == {"detail": "internal error; the server log has the details",
                     "error": "InternalError"}  # fmt: skip
    assert b"a bug in a route" not in answers[0]
    logged = [r for r in caplog.records if "internal error on GET /test/bug" in r.getMessage()]
    assert logged and logged[0].exc_info and "a bug in a route" in str(logged[0].exc_info[1])
