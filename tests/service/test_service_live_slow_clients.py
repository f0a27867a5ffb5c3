"""Slow clients are timed out (issue 22, item 4), against a real ``ident serve`` on loopback.

Before: uvicorn timed out only idle keep-alive connections; a connection opened and left
silent, a request head sent a byte at a time or a body that stopped half-way held its socket
for good. Now the head has ``IDENT_HEADER_TIMEOUT_S`` from the connection's start (or the
head's first byte) and the body ``IDENT_BODY_TIMEOUT_S`` between two reads; both answer 408
and close (a connection that sent nothing is closed without an answer). The server runs here
with 1.5 s for each; the positive controls send as slowly as the deadlines allow and succeed:
a head in two parts, a body paused under the deadline many times over a longer total time,
keep-alive pauses longer than the head deadline, a websocket silent past both.
"""

from __future__ import annotations

import json
import socket
import time

import httpx
import pytest
from websockets.sync.client import connect

from ident.robot import datasets_dir
from tests.service.conftest import LiveServer
from tests.service.raw_http import read_response

API_KEY = "slow-client-key-0123456789"
DEADLINE_S = 1.5
SLACK_S = 1.5  # the loop's timer resolution, a loaded 2-core machine


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> LiveServer:
    data = tmp_path_factory.mktemp("slow") / "data"
    env = {
        "IDENT_API_KEY": API_KEY,
        "IDENT_HEADER_TIMEOUT_S": str(DEADLINE_S),
        "IDENT_BODY_TIMEOUT_S": str(DEADLINE_S),
    }
    live = LiveServer(data, env).start()
    yield live
    live.stop()


def opened(server: LiveServer) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=30)
    sock.settimeout(30)
    return sock


def read_until_closed(sock: socket.socket) -> bytes:
    """Everything the server sends until it closes the connection."""
    out = b""
    while chunk := sock.recv(65536):
        out += chunk
    return out


def health_request() -> bytes:
    return f"GET /health HTTP/1.1\r\nhost: x\r\nx-api-key: {API_KEY}\r\n\r\n".encode()


def assert_alive(server: LiveServer) -> None:
    assert httpx.get(f"{server.url}/health", timeout=10).status_code == 200
    assert server.proc.poll() is None


@pytest.mark.parametrize(
    ("sent", "answer"),
    [
        # nothing of a request: closed without an answer, as an idle keep-alive connection
        (b"", b""),
        (b"GET /health HTTP/1.1\r\nhost: x\r\n", b"HTTP/1.1 408 Request Timeout"),
    ],
    ids=["silent", "a partial head"],
)
def test_a_head_not_sent_in_time_is_closed_at_the_deadline(server, sent, answer):
    with opened(server) as sock:
        sock.sendall(sent)
        start = time.monotonic()
        got = read_until_closed(sock)
    elapsed = time.monotonic() - start
    assert got.startswith(answer) and bool(got) == bool(answer), got[:200]
    if answer:
        assert b"the request's headers were not received within 1.5 s" in got
    assert DEADLINE_S - 0.1 <= elapsed <= DEADLINE_S + SLACK_S, elapsed
    assert_alive(server)


def test_a_head_trickled_a_byte_at_a_time_is_cut_at_the_deadline(server):
    """Steady bytes do not extend the head's deadline: it runs from the first byte."""
    with opened(server) as sock:
        sock.sendall(b"GET /health HTTP/1.1\r\n")
        start = time.monotonic()
        closed = None
        for _ in range(40):  # up to 8 s of one header byte per 0.2 s
            try:
                sock.sendall(b"x")
            except OSError:
                closed = time.monotonic()
                break
            time.sleep(0.2)
            sock.setblocking(False)
            try:
                if sock.recv(65536, socket.MSG_PEEK):
                    closed = time.monotonic()
                    break
            except BlockingIOError:
                pass
            finally:
                sock.setblocking(True)
        assert closed is not None, "the trickled head was never cut"
        assert closed - start <= DEADLINE_S + SLACK_S, closed - start
        sock.settimeout(10)
        try:
            answer = read_until_closed(sock)
        except ConnectionResetError:  # our last bytes raced the close: the 408 may be lost
            answer = b"HTTP/1.1 408 "
        assert answer.startswith(b"HTTP/1.1 408 "), answer[:200]
    assert_alive(server)


def multipart(name: str, content: bytes, boundary: str = "slowboundary") -> tuple[bytes, bytes]:
    """The head and the body of a ``POST /logs`` uploading ``content`` as file ``name``."""
    body = (
        (
            f'--{boundary}\r\ncontent-disposition: form-data; name="file"; filename="{name}"\r\n'
            "content-type: text/csv\r\n\r\n"
        ).encode()
        + content
        + f"\r\n--{boundary}--\r\n".encode()
    )
    head = (
        f"POST /logs HTTP/1.1\r\nhost: x\r\nx-api-key: {API_KEY}\r\n"
        f"content-type: multipart/form-data; boundary={boundary}\r\n"
        f"content-length: {len(body)}\r\n\r\n"
    ).encode()
    return head, body


def stored_logs(server: LiveServer) -> int:
    r = httpx.get(f"{server.url}/logs", headers={"X-API-Key": API_KEY}, timeout=10)
    return r.json()["total"]


def test_a_body_that_stops_half_way_gets_408_and_nothing_is_stored(server):
    before = stored_logs(server)
    log = (datasets_dir() / "logs" / "planar3_excitation.csv").read_bytes()
    head, body = multipart("half.csv", log)
    with opened(server) as sock:
        sock.sendall(head + body[: len(body) // 2])
        start = time.monotonic()
        answer = read_until_closed(sock)
        elapsed = time.monotonic() - start
    assert answer.startswith(b"HTTP/1.1 408 "), answer[:200]
    assert b"the request's body stopped for more than 1.5 s" in answer
    assert DEADLINE_S - 0.1 <= elapsed <= DEADLINE_S + SLACK_S, elapsed
    assert_alive(server)
    assert stored_logs(server) == before


def test_a_head_in_two_parts_within_the_deadline_is_answered(server):
    with opened(server) as sock:
        request = health_request()
        sock.sendall(request[:20])
        time.sleep(DEADLINE_S / 2)
        sock.sendall(request[20:])
        answer = read_response(sock)
    assert answer.startswith(b"HTTP/1.1 200 "), answer[:200]


def test_keep_alive_pauses_longer_than_the_head_deadline_keep_the_connection(server):
    """Between two requests the keep-alive timeout (5 s) applies, not the head's 1.5 s."""
    with opened(server) as sock:
        sock.sendall(health_request())
        assert read_response(sock).startswith(b"HTTP/1.1 200 ")
        time.sleep(DEADLINE_S + 1.0)
        sock.sendall(health_request())
        assert read_response(sock).startswith(b"HTTP/1.1 200 ")


def test_a_slow_steady_upload_longer_than_the_body_deadline_is_stored(server):
    """Six pauses of 0.5 s: 3 s in all, twice the deadline, never 1.5 s without a byte."""
    log = (datasets_dir() / "logs" / "planar3_excitation.csv").read_bytes()
    head, payload = multipart("slow.csv", log)
    parts = [payload[i * len(payload) // 6 : (i + 1) * len(payload) // 6] for i in range(6)]
    start = time.monotonic()
    with opened(server) as sock:
        sock.sendall(head)
        for part in parts:
            time.sleep(0.5)
            sock.sendall(part)
        answer = read_response(sock)
    assert time.monotonic() - start > 2 * DEADLINE_S
    assert answer.split(b"\r\n")[0] in (b"HTTP/1.1 200 OK", b"HTTP/1.1 201 Created"), answer[:300]
    stored = json.loads(answer.partition(b"\r\n\r\n")[2])
    assert stored["size"] == len(log)


def test_a_websocket_silent_past_both_deadlines_stays_open(server):
    with connect(f"{server.ws_url}/stream/identify?api_key={API_KEY}") as ws:
        time.sleep(2 * DEADLINE_S + 0.5)
        ws.send(json.dumps({"robot": "planar3"}))
        first = json.loads(ws.recv(timeout=30))
    assert first["type"] == "ready", first
