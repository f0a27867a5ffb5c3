"""Operations over a real uvicorn: ``/metrics`` moving with the work done, request ids, one JSON
log line per request."""

from __future__ import annotations

import json
import time

import httpx
import pytest
from prometheus_client.parser import text_string_to_metric_families
from websockets.sync.client import connect

from ident.robot import datasets_dir
from tests.service.conftest import API_KEY
from tests.service.waiting import wait

HEADERS = {"X-API-Key": API_KEY}
CSV = datasets_dir() / "logs" / "planar3_excitation.csv"


def scrape(client: httpx.Client) -> dict[tuple[str, tuple], float]:
    """Every sample of ``/metrics`` by (name, sorted labels)."""
    r = client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    return {
        (s.name, tuple(sorted(s.labels.items()))): s.value
        for family in text_string_to_metric_families(r.text)
        for s in family.samples
    }


def value(samples, name: str, **labels) -> float:
    return samples.get((name, tuple(sorted(labels.items()))), 0.0)


def test_metrics_move_with_requests_uploads_jobs_and_streams(live_server_factory):
    server = live_server_factory(IDENT_API_KEY=API_KEY).start()
    with httpx.Client(base_url=server.url, headers=HEADERS, timeout=60) as client:
        before = scrape(client)
        up = client.post("/logs", files={"file": (CSV.name, CSV.read_bytes(), "text/csv")})
        assert up.status_code == 201
        job = client.post("/estimates", json={"log_ids": [up.json()["id"]], "robot": "planar3"})
        assert job.status_code == 202
        assert wait(client, job.json()["id"])["status"] == "done"
        with connect(f"{server.ws_url}/stream/identify", additional_headers=HEADERS) as ws:
            ws.send(json.dumps({"type": "config", "robot": "planar3", "method": "rls"}))
            assert json.loads(ws.recv())["type"] == "ready"
        assert httpx.get(f"{server.url}/robots").status_code == 401  # counted too
        deadline = time.monotonic() + 20  # job counts: refreshed at the runner's heartbeat
        while True:
            after = scrape(client)
            done = value(after, "ident_jobs", state="done") - value(
                before, "ident_jobs", state="done"
            )
            if done == 1 or time.monotonic() > deadline:
                break
            time.sleep(0.2)
    assert done == 1
    assert value(after, "ident_job_queue_depth") == 0
    post_logs = {"method": "POST", "route": "/logs", "status": "201"}
    assert value(after, "ident_http_requests_total", **post_logs) == 1
    assert value(before, "ident_http_requests_total", **post_logs) == 0
    assert value(after, "ident_http_requests_total", method="POST", route="/estimates",
                 status="202") == 1  # fmt: skip
    polls = value(after, "ident_http_requests_total", method="GET", route="/estimates/{job_id}",
                  status="200")  # fmt: skip
    assert polls >= 1
    assert value(after, "ident_http_requests_total", method="GET", route="unmatched",
                 status="401") == 1  # fmt: skip
    # the latency histogram counts the same requests; the upload's bytes were received
    assert value(after, "ident_http_request_duration_seconds_count", method="POST",
                 route="/logs") == 1  # fmt: skip
    received = value(after, "ident_http_request_bytes_total", route="/logs")
    assert CSV.stat().st_size <= received <= CSV.stat().st_size + 1024  # the file + multipart
    opened = value(after, "ident_stream_sessions_opened_total")
    assert opened - value(before, "ident_stream_sessions_opened_total") == 1
    assert value(after, "ident_stream_sessions_open") == 0


def test_metrics_need_the_key(live_server_factory):
    server = live_server_factory(IDENT_API_KEY=API_KEY).start()
    assert httpx.get(f"{server.url}/metrics").status_code == 401


@pytest.mark.parametrize(
    ("given", "echoed"),
    [("trace-42.a_b", True), ("", False), ("x" * 65, False), ("bad id\\n", False)],
)
def test_request_ids_are_echoed_when_safe_and_logged_as_json(live_server_factory, given, echoed):
    server = live_server_factory().start()
    r = httpx.get(f"{server.url}/estimates/est-0123456789abcdef", headers={"X-Request-ID": given})
    assert r.status_code == 404
    rid = r.headers["x-request-id"]
    assert (rid == given) == echoed
    assert rid and len(rid) <= 64
    server.stop()  # the log is complete
    lines = []
    for line in server.log_path.read_text().splitlines():
        if line.startswith("{"):
            entry = json.loads(line)
            if entry.get("request_id") == rid:
                lines.append(entry)
    assert len(lines) == 1, server.log_path.read_text()[-2000:]
    entry = lines[0]
    assert entry["route"] == "/estimates/{job_id}" and entry["status"] == 404
    assert entry["method"] == "GET" and entry["level"] == "info" and entry["duration_ms"] > 0
    assert "est-0123456789abcdef" not in json.dumps(entry)  # templates, not ids or queries


def test_every_change_of_a_jobs_state_is_one_json_line_with_its_reason(live_server_factory):
    """queued -> running -> done; a worker that dies: failed with why; a cancel: cancelled."""
    server = live_server_factory(IDENT_TEST_HOOKS="1").start()
    with httpx.Client(base_url=server.url, timeout=60) as client:
        log_id = client.post(
            "/logs", files={"file": (CSV.name, CSV.read_bytes(), "text/csv")}
        ).json()["id"]

        def start(**options) -> str:
            body = {"log_ids": [log_id], "robot": "planar3", "options": options}
            r = client.post("/estimates", json=body)
            assert r.status_code == 202, r.text
            return r.json()["id"]

        ok = start()
        assert wait(client, ok)["status"] == "done"
        crashed = start(test_hook="exit")
        assert wait(client, crashed)["status"] == "failed"
        stalled = start(test_hook="sleep:60")
        wait(client, stalled, statuses=("running",))
        assert client.post(f"/estimates/{stalled}/cancel").status_code == 200
    server.stop()
    events: dict[str, list[dict]] = {}
    for line in server.log_path.read_text().splitlines():
        if line.startswith("{"):
            entry = json.loads(line)
            if entry.get("event") == "job":
                events.setdefault(entry["job_id"], []).append(entry)
    assert [e["status"] for e in events[ok]] == ["queued", "running", "done"]
    assert [e["status"] for e in events[crashed]] == ["queued", "running", "failed"]
    failed = events[crashed][-1]
    assert failed["error_type"] == "WorkerCrashed" and "died" in failed["reason"]
    assert failed["level"] == "warning"
    assert [e["status"] for e in events[stalled]] == ["queued", "running", "cancelled"]
    assert events[stalled][-1]["reason"] == "cancelled by a request"
    assert all(e["ts"] and e["logger"] == "ident_service.jobs.events" for e in events[ok])


def test_sigterm_closes_streams_with_1001_marks_jobs_and_stops_in_time(live_server_factory):
    """A graceful shutdown: open streams are told 1001 (going away) with a reason, the job in
    flight is marked interrupted, and the process exits within its shutdown timeout."""
    import signal

    from websockets.exceptions import ConnectionClosed

    server = live_server_factory(IDENT_TEST_HOOKS="1", IDENT_SHUTDOWN_TIMEOUT_S="5").start()
    with httpx.Client(base_url=server.url, timeout=60) as client:
        log_id = client.post(
            "/logs", files={"file": (CSV.name, CSV.read_bytes(), "text/csv")}
        ).json()["id"]
        body = {"log_ids": [log_id], "robot": "planar3", "options": {"test_hook": "sleep:120"}}
        job = client.post("/estimates", json=body).json()["id"]
        wait(client, job, statuses=("running",))
    ws = connect(f"{server.ws_url}/stream/identify")
    ws.send(json.dumps({"type": "config", "robot": "planar3", "method": "rls"}))
    assert json.loads(ws.recv())["type"] == "ready"
    start = time.monotonic()
    server.proc.send_signal(signal.SIGTERM)
    with pytest.raises(ConnectionClosed):
        while True:
            ws.recv(timeout=20)
    assert ws.close_code == 1001 and "shutting down" in ws.close_reason
    server.proc.wait(timeout=30)
    assert time.monotonic() - start < 5 + 10  # the timeout, and the lifespan's end
    events = [json.loads(line) for line in server.log_path.read_text().splitlines()
              if line.startswith("{")]  # fmt: skip
    marked = [e for e in events if e.get("event") == "job" and e["job_id"] == job]
    assert marked[-1]["status"] == "interrupted", marked
