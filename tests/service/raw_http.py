"""HTTP/1.1 by hand over a socket, for tests that need what a client library hides (one TCP
connection kept across answers, half-sent requests), and a ``/health`` poller."""

from __future__ import annotations

import socket
import threading
import time

import httpx


def read_response(sock: socket.socket) -> bytes:
    """One response with a ``content-length`` body, head and body, from ``sock``."""
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        assert chunk, f"the connection was closed before a whole head: {data[:200]!r}"
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.lower().split(b"\r\n")
    length = next(int(line.split(b":")[1]) for line in lines if line.startswith(b"content-length"))
    while len(body) < length:
        chunk = sock.recv(65536)
        assert chunk, "the connection was closed mid-answer"
        body += chunk
    return head + b"\r\n\r\n" + body


def poll_health(url: str, stop: threading.Event, latencies: list[float]) -> None:
    """``GET {url}/health`` every 20 ms until ``stop``; each answer's time, s, appended."""
    with httpx.Client(timeout=30) as client:
        while not stop.is_set():
            t0 = time.perf_counter()
            assert client.get(f"{url}/health").status_code == 200
            latencies.append(time.perf_counter() - t0)
            time.sleep(0.02)
