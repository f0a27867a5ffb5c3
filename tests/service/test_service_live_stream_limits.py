"""What streams may hold in the server (issue 22, item 2), over a real ``ident serve``.

Before: 40 streams on a 256-joint robot (the documented URDF maximum) held /health for 17 s
and the server ignored SIGTERM: each stream set up 1281 base parameters in the server (9 s)
and fed slices of 8192 rows holding the interpreter lock for minutes. Now a streamed robot has
at most ``IDENT_MAX_STREAM_JOINTS`` joints (larger ones are identified by jobs), at most
``IDENT_MAX_STREAMS`` streams are open (one more: 1013), the identifiers run in two threads
at a time in slices of about 20 ms, and /health stays fast with busy streams.
"""

from __future__ import annotations

import json
import threading
import time

import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tests.ingest import bombs
from tests.service.raw_http import poll_health

pytestmark = pytest.mark.slow


def configure(server, robot: str):
    """An open stream on ``robot`` and its ready message (or the close it got)."""
    ws = connect(f"{server.ws_url}/stream/identify", open_timeout=30)
    try:
        ws.send(json.dumps({"robot": robot, "method": "rls"}))
        return ws, json.loads(ws.recv(timeout=120))
    except ConnectionClosed:  # closed before the configuration was read
        return ws, None


def closed_with(ws) -> tuple[int, str]:
    """The close code and reason of a stream the server closes."""
    try:
        while True:
            ws.recv(timeout=30)
    except ConnectionClosed as exc:
        return exc.rcvd.code, exc.rcvd.reason


def upload_chain(server, joints: int) -> str:
    urdf = bombs.chain_urdf(joints).encode()
    r = httpx.post(f"{server.url}/robots", files={"file": ("chain.urdf", urdf)}, timeout=60)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_a_robot_of_more_joints_than_max_stream_joints_is_refused_at_once(
    live_server_factory, tmp_path
):
    server = live_server_factory().start()
    robot = upload_chain(server, 65)
    start = time.monotonic()
    ws, ready = configure(server, robot)
    assert ready["type"] == "error" and ready["code"] == 4400, ready
    code, reason = closed_with(ws)
    assert code == 4400 and "65 joints, more than 64 (IDENT_MAX_STREAM_JOINTS)" in reason
    assert time.monotonic() - start < 5.0
    # positive control: under a raised limit the same robot streams
    roomy = live_server_factory(tmp_path / "roomy", IDENT_MAX_STREAM_JOINTS="65").start()
    ws, ready = configure(roomy, upload_chain(roomy, 65))
    with ws:
        assert ready["type"] == "ready" and ready["robot"] == "chain", ready


def test_one_stream_past_max_streams_gets_1013_until_one_closes(live_server_factory):
    server = live_server_factory(IDENT_MAX_STREAMS="3").start()
    opened = [configure(server, "planar3") for _ in range(3)]
    assert all(ready["type"] == "ready" for _, ready in opened)
    ws, answer = configure(server, "planar3")
    assert answer is None or (answer["type"] == "error" and answer["code"] == 1013), answer
    code, reason = closed_with(ws)
    assert code == 1013 and "IDENT_MAX_STREAMS" in reason
    opened[0][0].close()
    time.sleep(0.5)  # the server sees the close
    ws, ready = configure(server, "planar3")  # a slot is free again
    with ws:
        assert ready["type"] == "ready", ready
    for ws, _ in opened[1:]:
        ws.close()


def test_health_stays_fast_while_streams_are_busy(live_server_factory):
    """Six Panda streams sending 20 000-row binary frames as fast as they are answered."""
    server = live_server_factory().start()
    ws, ready = configure(server, "panda")  # warm up: the estimators' imports, Panda's setup
    ws.close()
    assert ready["type"] == "ready", ready
    latencies, stop, done = [], threading.Event(), []

    def stream(seed: int):
        ws, ready = configure(server, "panda")
        with ws:
            width = ready["row_width"]
            t = 0.0
            rng = np.random.default_rng(seed)
            for _ in range(4):
                n = 20_000
                rows = np.empty((n, width))
                rows[:, 0] = t + np.arange(1, n + 1) * 1e-3
                rows[:, 1:] = rng.normal(size=(n, width - 1))
                t = rows[-1, 0]
                ws.send(rows.astype("<f8").tobytes())
            ws.send(json.dumps({"type": "end"}))
            while True:
                message = json.loads(ws.recv(timeout=300))
                if message["type"] == "estimate" and message["n_samples"] == 80_000:
                    done.append(message)
                    break

    poller = threading.Thread(target=poll_health, args=(server.url, stop, latencies))
    poller.start()
    workers = [threading.Thread(target=stream, args=(k,)) for k in range(6)]
    start = time.monotonic()
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    elapsed = time.monotonic() - start
    stop.set()
    poller.join()
    print(f"\n6 Panda streams, 80 000 samples each in {elapsed:.1f} s: /health max "
          f"{max(latencies):.3f} s, median {np.median(latencies):.3f} s over "
          f"{len(latencies)} polls")  # fmt: skip
    assert len(done) == 6
    assert len(latencies) > 20 and max(latencies) < 0.5, max(latencies)
