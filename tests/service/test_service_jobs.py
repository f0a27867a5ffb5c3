"""Jobs: a crashed or over-time worker fails its own job only; ownership across processes."""

from __future__ import annotations

import datetime as dt
import sqlite3
import time

import pytest
from fastapi.testclient import TestClient

from ident_service.app import create_app
from ident_service.owner import Owner, owner_gone, this_process
from ident_service.settings import Limits, Settings
from ident_service.storage import JobRow, Storage
from tests.service.logdata import write_exciting_log
from tests.service.waiting import wait


@pytest.fixture
def hooked(tmp_path, request):
    limit = getattr(request, "param", 3600.0)
    settings = Settings(
        data_dir=tmp_path / "data",
        test_hooks=True,
        heartbeat_s=0.5,
        limits=Limits(max_job_seconds=limit),
    )
    with TestClient(create_app(settings)) as client:
        csv = write_exciting_log(tmp_path / "x.csv", duration=1.0)
        log = client.post("/logs", files={"file": ("x.csv", csv.read_bytes())}).json()
        yield client, log["id"]


def job(client, log_id: str, **options) -> str:
    body = {"log_ids": [log_id], "robot": "planar3", "form": "accel", "report": False}
    r = client.post("/estimates", json={**body, "options": options})
    assert r.status_code == 202, r.text
    return r.json()["id"]


def test_a_crashing_worker_fails_its_own_job_and_the_next_job_runs(hooked):
    client, log_id = hooked
    crash = job(client, log_id, test_hook="exit")  # the worker calls os._exit
    after = [job(client, log_id)]  # queued behind it, on the same single worker
    crashed = wait(client, crash)
    assert crashed["status"] == "failed" and crashed["error_type"] == "WorkerCrashed"
    assert "other jobs are not affected" in crashed["error"]
    for job_id in after:  # before: BrokenProcessPool failed every queued job
        done = wait(client, job_id)
        assert done["status"] == "done", done["error"]
    # the crashed job re-runs (without its hook: the request carries none)
    assert client.post(f"/estimates/{crash}/rerun").status_code == 202
    assert wait(client, crash)["status"] == "done"


@pytest.mark.parametrize("hooked", [2.0], indirect=True)
def test_a_job_over_the_time_limit_fails_and_the_worker_is_replaced(hooked):
    client, log_id = hooked
    t0 = time.monotonic()
    slow = job(client, log_id, test_hook="sleep:600")
    failed = wait(client, slow)
    assert failed["status"] == "failed" and failed["error_type"] == "JobTimeout"
    assert "2 s" in failed["error"] and "IDENT_MAX_JOB_SECONDS" in failed["error"]
    assert time.monotonic() - t0 < 60  # stopped near the 2 s limit, not after the 600 s sleep
    # the next job runs on a new worker: one that exits at once, so the (loaded) machine's
    # speed does not matter; a killed worker could not pick it up
    nxt = wait(client, job(client, log_id, test_hook="exit"))
    assert nxt["error_type"] == "WorkerCrashed"


def test_health_reports_the_running_job(hooked, tmp_path):
    client, log_id = hooked
    gate = tmp_path / "gate"  # the job runs until this file exists
    slow = job(client, log_id, test_hook=f"wait:{gate}")
    deadline = time.monotonic() + 30
    seen = 0
    while time.monotonic() < deadline and not seen:
        seen = client.get("/health").json()["jobs_running"]
        time.sleep(0.2)
    assert seen == 1  # before: always 0
    gate.touch()
    assert wait(client, slow)["status"] == "done"
    time.sleep(1.0)  # a heartbeat refreshes the counts
    assert client.get("/health").json()["jobs_running"] == 0


def test_unknown_options_and_test_hooks_without_the_setting_are_422(client, tmp_path):
    csv = write_exciting_log(tmp_path / "x.csv", duration=0.3)
    log_id = client.post("/logs", files={"file": ("x.csv", csv.read_bytes())}).json()["id"]
    for options in ({"bogus": 1}, {"test_hook": "exit"}):
        r = client.post(
            "/estimates", json={"log_ids": [log_id], "robot": "planar3", "options": options}
        )
        assert r.status_code == 422 and "unknown options" in r.json()["detail"]
    r = client.post("/estimates", json={"log_ids": [log_id], "robot": "planar3", "extra": 1})
    assert r.status_code == 422 and "extra" in r.json()["detail"]
    r = client.post(
        "/estimates",
        json={
            "log_ids": [log_id],
            "robot": "planar3",
            "method": "rls",
            "options": {"forgetting": 0.999},
        },
    )
    assert r.status_code == 202  # positive control: an option the method takes


def test_owner_liveness():
    me = this_process()
    assert Owner.parse(me.id) == me and me.alive()
    dead = Owner(me.host, me.namespace, me.pid, me.start_ms - 10_000, "x")  # a reused PID
    assert not dead.alive()
    now = dt.datetime.now(dt.UTC)
    remote = Owner("elsewhere", "1", 1, 1, "y").id
    assert not owner_gone(remote, now, stale_after=30, now=now)
    assert owner_gone(remote, now - dt.timedelta(seconds=31), stale_after=30, now=now)
    assert owner_gone(None, now, stale_after=30) and owner_gone("garbage", now, stale_after=30)


def test_startup_leaves_the_jobs_of_live_owners_alone(tmp_path):
    settings = Settings(data_dir=tmp_path / "data")
    storage = Storage(settings.data_dir, settings.resolved_database_url)
    now = dt.datetime.now(dt.UTC)
    me, remote = this_process().id, Owner("elsewhere", "1", 1, 1, "y").id
    with storage.session() as s:
        s.add(JobRow(id="est-00000000000000a1", status="running", request={}, owner=me,
                     heartbeat_at=now))  # fmt: skip
        s.add(JobRow(id="est-00000000000000a2", status="running", request={}, owner=remote,
                     heartbeat_at=now))  # fmt: skip
        s.add(JobRow(id="est-00000000000000a3", status="running", request={}, owner=remote,
                     heartbeat_at=now - dt.timedelta(hours=1)))  # fmt: skip
    assert storage.interrupt_orphans(30.0) == ["est-00000000000000a3"]
    assert storage.interrupt_owned(me) == ["est-00000000000000a1"]
    storage.close()


def test_an_old_database_gets_the_new_columns_and_the_unique_index(tmp_path):
    path = tmp_path / "old.sqlite3"
    with sqlite3.connect(path) as conn:  # the schema of the previous version
        conn.executescript(
            """
            CREATE TABLE jobs (id VARCHAR(40) PRIMARY KEY, status VARCHAR(16), request JSON,
                result JSON, error TEXT, error_type VARCHAR(64), figures JSON, attempts INTEGER,
                duration_s FLOAT, created_at DATETIME, started_at DATETIME, finished_at DATETIME);
            CREATE TABLE logs (id VARCHAR(40) PRIMARY KEY, sha256 VARCHAR(64), format VARCHAR(8),
                filename VARCHAR(255), size INTEGER, summary JSON, created_at DATETIME);
            INSERT INTO jobs (id, status, request, figures, attempts)
                VALUES ('est-00000000000000ff', 'running', '{}', '[]', 1);
            """
        )
    storage = Storage(tmp_path / "data", f"sqlite:///{path}")
    with sqlite3.connect(path) as conn:
        columns = {row[1] for row in conn.execute("PRAGMA table_info(jobs)")}
        indexes = {row[1]: row[2] for row in conn.execute("PRAGMA index_list(logs)")}
    assert {"owner", "heartbeat_at"} <= columns
    assert indexes.get("ux_logs_owner_sha256") == 1  # unique (per owner)
    assert storage.interrupt_orphans(30.0) == ["est-00000000000000ff"]  # no owner: orphaned
    storage.close()


def test_a_worker_bug_is_recorded_without_server_paths():
    from ident_service.worker import run_job

    outcome = run_job({"robot": {"kind": "builtin", "name": "planar3", "id": "planar3"}})
    assert outcome["status"] == "failed" and outcome["error_type"] == "InternalError"
    assert "KeyError" in outcome["error"] and "<server path>" in outcome["error"]
    assert "/service/" not in outcome["error"] and ".py" not in outcome["error"]  # before: both
