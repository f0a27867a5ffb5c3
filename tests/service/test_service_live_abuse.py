"""A real ``ident serve`` under abuse: the largest frames, two servers on one data directory,
identical concurrent uploads, kill -9 with a job in flight."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import psutil
import pytest

from ident.robot import datasets_dir
from ident_service.settings import Limits
from tests.service.raw_http import poll_health
from tests.service.waiting import wait

pytestmark = pytest.mark.slow
MCAP = datasets_dir() / "logs" / "planar3_excitation.mcap"


def test_health_answers_within_a_second_during_the_largest_frames(live_server_factory):
    server = live_server_factory().start()
    limits = Limits()
    for kind, size in (("bytes", limits.max_frame_bytes), ("text", limits.max_text_frame_bytes)):
        sender = subprocess.Popen(
            [sys.executable, "-m", "tests.service.ws_sender", f"{server.ws_url}/stream/identify",
             kind, str(size), str(limits.max_frame_rows)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            ready = sender.stdout.readline().split()
            assert ready[0] == "READY"  # the largest allowed: by bytes or by rows
            assert int(ready[1]) > 0.9 * min(size, 8 * 10 * limits.max_frame_rows)
            stop, latencies = threading.Event(), []
            poller = threading.Thread(target=poll_health, args=(server.url, stop, latencies))
            poller.start()
            time.sleep(0.5)
            sender.stdin.write("\n")
            sender.stdin.flush()
            reply = sender.stdout.readline()
            time.sleep(0.2)
            stop.set()
            poller.join()
        finally:
            sender.kill()
            sender.wait()
        assert reply.startswith("REPLY"), reply
        message = json.loads(reply.split(" ", 1)[1])
        assert message["type"] == "estimate", message
        assert message["n_samples"] > 1000  # it was processed
        assert len(latencies) >= 5 and max(latencies) < 1.0, (kind, max(latencies))
        print(f"{kind} frame of {ready[1]} bytes: /health max {max(latencies):.3f} s")


def during_health_polls(url: str, request) -> tuple[httpx.Response, float]:
    """``request()``'s answer and the slowest ``GET /health`` while it ran, s."""
    stop, latencies = threading.Event(), []
    poller = threading.Thread(target=poll_health, args=(url, stop, latencies))
    poller.start()
    try:
        time.sleep(0.3)
        answer = request()
        time.sleep(0.2)
    finally:
        stop.set()
        poller.join()
    assert len(latencies) >= 5
    return answer, max(latencies)


def members_body(n: int) -> bytes:
    """A POST /estimates body whose ``known`` has ``n`` keys (``n + 3`` members in all)."""
    known = ",".join(f'"k{i}":0' for i in range(n))
    return (
        '{"robot": "planar3", "log_ids": ["log-0123456789abcdef"], "known": {' + known + "}}"
    ).encode()


@pytest.mark.parametrize("members", [1_800_000, 99_998])
def test_a_body_of_too_many_members_is_refused_before_decoding(live_server_factory, members):
    """1.8 M keys in ``known`` (25 MB, under the 32 MiB body limit) held /health for seconds
    while they were decoded and validated on the loop; now the members are counted on the raw
    text: 413 at once. With the limit set out of the way the same body shows what it cost."""
    body = members_body(members)
    assert len(body) < Limits().max_json_body_bytes
    headers = {"content-type": "application/json"}
    for limit, status in ((None, 413), ("1000000000", None)):
        env = {} if limit is None else {"IDENT_MAX_JSON_MEMBERS": limit}
        server = live_server_factory(**env).start()

        def post(server=server) -> httpx.Response:
            return httpx.post(f"{server.url}/estimates", content=body, headers=headers, timeout=120)

        answer, slowest = during_health_polls(server.url, post)
        print(f"{members} members, IDENT_MAX_JSON_MEMBERS={limit or 'default'}: "
              f"{answer.status_code}, /health max {slowest:.3f} s")  # fmt: skip
        server.stop()
        if status is None:  # the limit out of the way: decoded and validated
            assert answer.status_code in (404, 422), answer.text
            continue
        assert answer.status_code == 413, answer.text
        assert f"JSON of {members + 3} object members exceeds the limit of 100000" in answer.text
        assert slowest < 1.0, slowest
    # positive control: the limit itself passes the check (and fails later, on the log)
    server = live_server_factory().start()
    r = httpx.post(f"{server.url}/estimates", content=members_body(99_997), headers=headers,
                   timeout=120)  # fmt: skip
    assert r.status_code in (404, 422) and "object members" not in r.text, r.text


def table_body(rows: int) -> bytes:
    """A feedforward request of a 3-joint table trajectory of ``rows`` rows."""
    t = ",".join(f"{i * 0.001:.6f}" for i in range(rows))
    q = ",".join("[0.123456789,0.234567891,0.345678912]" for _ in range(rows))
    return f'{{"trajectory": {{"kind": "table", "t": [{t}], "q": [{q}]}}}}'.encode()


def test_a_large_body_for_a_job_not_there_is_404_before_it_is_read(live_server_factory):
    """28 MB for POST /estimates/{id}/feedforward of an unknown (or another owner's) job was
    decoded and validated before the 404 (2.5 s of /health held, +0.9 GB); now the job is
    looked up first. Positive control: the same body for a finished job is read (and refused
    on its rows, a 422)."""
    body = table_body(650_000)
    assert 25e6 < len(body) < Limits().max_json_body_bytes
    server = live_server_factory().start()
    headers = {"content-type": "application/json"}
    with httpx.Client(base_url=server.url, timeout=180) as client:
        log = client.post("/logs", files={"file": (MCAP.name, MCAP.read_bytes())}).json()
        job = client.post("/estimates", json={"log_ids": [log["id"]], "robot": "planar3"}).json()
        assert wait(client, job["id"])["status"] == "done"
        rss_before = psutil.Process(server.proc.pid).memory_info().rss
        for job_id, status in (("job-0123456789abcdef", 404), (job["id"], 422)):

            def post(job_id=job_id) -> httpx.Response:
                start = time.perf_counter()
                answer = client.post(
                    f"/estimates/{job_id}/feedforward", content=body, headers=headers
                )
                answer.elapsed_s = time.perf_counter() - start
                return answer

            answer, slowest = during_health_polls(server.url, post)
            grown = psutil.Process(server.proc.pid).memory_info().rss - rss_before
            print(f"{len(body) / 1e6:.0f} MB to {status}: {answer.elapsed_s:.2f} s, /health max "
                  f"{slowest:.3f} s, server RSS +{grown / 1e6:.0f} MB")  # fmt: skip
            assert answer.status_code == status, answer.text[:300]
            if status == 404:
                assert "no estimate 'job-0123456789abcdef'" in answer.json()["detail"]
                assert slowest < 0.5, slowest
                assert grown < 100e6, grown
            else:
                assert "IDENT_MAX_REQUEST_ROWS" in answer.json()["detail"]
        assert client.get("/health").status_code == 200  # the connection and the server kept


def running_job(client: httpx.Client, log_id: str, hook: str) -> dict:
    """A job whose worker stalls (``sleep:SECONDS`` or ``wait:PATH``), once it runs."""
    body = {"log_ids": [log_id], "robot": "planar3", "method": "ols", "report": False,
            "options": {"test_hook": hook}}  # fmt: skip
    job = client.post("/estimates", json=body).json()
    return wait(client, job["id"], statuses=("running",))


def test_two_servers_on_one_data_dir_and_a_kill_9(live_server_factory, tmp_path):
    data = tmp_path / "shared-data"
    a = live_server_factory(data, IDENT_TEST_HOOKS="1").start()
    b = live_server_factory(data, IDENT_TEST_HOOKS="1").start()
    payload = MCAP.read_bytes()

    def upload(url: str) -> httpx.Response:
        return httpx.post(f"{url}/logs", files={"file": (MCAP.name, payload)}, timeout=120)

    with ThreadPoolExecutor(4) as pool:  # 4 identical uploads at once, to both servers
        answers = list(pool.map(upload, [a.url, b.url, a.url, b.url]))
    assert sorted(r.status_code for r in answers) in ([200, 200, 200, 201], [200, 200, 201, 201])
    assert len({r.json()["id"] for r in answers}) == 1  # before: 4 rows with the same sha256
    log_id = answers[0].json()["id"]
    ca = httpx.Client(base_url=a.url, timeout=60)
    gate = tmp_path / "gate"  # the job runs until the test creates this file
    job = running_job(ca, log_id, f"wait:{gate}")
    b.stop()  # a graceful shutdown of the other server, while A runs the job
    assert ca.get(f"/estimates/{job['id']}").json()["status"] == "running"  # before: interrupted
    b2 = live_server_factory(data, IDENT_TEST_HOOKS="1").start()  # and a fresh start of B
    with httpx.Client(base_url=b2.url, timeout=60) as cb:
        assert cb.get(f"/estimates/{job['id']}").json()["status"] == "running"
        assert cb.get("/logs").json()["total"] == 1
        assert cb.post(f"/estimates/{job['id']}/rerun").status_code == 409  # never twice
        gate.touch()
        done = wait(cb, job["id"])
        assert done["status"] == "done" and done["attempts"] == 1, done

        # kill -9 of A while its worker runs a job: the worker dies with it, and B (alive on
        # the same host) sees the owner gone and marks the job interrupted
        job = running_job(ca, log_id, f"wait:{tmp_path / 'never'}")
        ca.close()
        workers = psutil.Process(a.proc.pid).children(recursive=True)
        assert workers, "no worker process was running"
        a.proc.send_signal(signal.SIGKILL)
        a.proc.wait()
        a.proc = None
        _gone, alive = psutil.wait_procs(workers, timeout=10)
        assert not alive, alive  # before: spawned workers outlived a kill -9 of the server
        row = wait(cb, job["id"], timeout=30)
        assert row["status"] == "interrupted" and "rerun" in row["error"]
