"""The service with ``IDENT_DASK_SCHEDULER``: a job runs on the cluster, survives a worker
killed under it (and a new one joining), and gives the estimate of the local process pool."""

from __future__ import annotations

import time

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from ident_service.app import create_app
from ident_service.settings import Settings
from tests.cluster.conftest import ran
from tests.service.conftest import LiveServer

REQUEST = {"robot": "panda", "method": "wls", "report": False}


def _upload(client, paths) -> list[str]:
    ids = []
    for path in paths:
        response = client.post("/logs", files={"file": (path.name, path.read_bytes())})
        assert response.status_code in (200, 201), response.text
        ids.append(response.json()["id"])
    return ids


def _without_cluster(tmp_path, paths) -> dict:
    """The same job on a service without the setting (its local process pool)."""
    settings = Settings(data_dir=tmp_path / "local-data")
    assert settings.dask_scheduler is None
    with TestClient(create_app(settings)) as client:
        job = client.post("/estimates", json={**REQUEST, "log_ids": _upload(client, paths)})
        assert job.status_code == 202, job.text
        client.app.state.runner.wait(timeout=300)
        return client.get(f"/estimates/{job.json()['id']}").json()


def _busy_worker(dask_client, prefix: str, timeout: float = 60.0) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for address, keys in dask_client.processing().items():
            if any(str(k).startswith(prefix) for k in keys):
                return address
        time.sleep(0.05)
    raise AssertionError(f"no task {prefix}* ran within {timeout} s")


def test_a_job_on_the_cluster_survives_a_worker_restart(two_workers, dask_client, panda_logs,
                                                        tmp_path):  # fmt: skip
    server = LiveServer(tmp_path / "data", {"IDENT_DASK_SCHEDULER": two_workers.address})
    start = time.time()
    try:
        server.start()
        with httpx.Client(base_url=server.url, timeout=30) as http:
            job = http.post("/estimates", json={**REQUEST, "log_ids": _upload(http, panda_logs)})
            assert job.status_code == 202, job.text
            job_id = job.json()["id"]
            victim = _busy_worker(dask_client, "ident-job-")  # the job's own task
            _busy_worker(dask_client, "ident-log-")  # ... has fanned out its logs
            assert http.get(f"/estimates/{job_id}").json()["status"] == "running"
            two_workers.kill(two_workers.name_of(dask_client, victim))
            two_workers.add_worker()  # a restart: a new worker joins
            deadline = time.monotonic() + 240
            while (row := http.get(f"/estimates/{job_id}").json())["status"] in (
                "queued", "running",
            ) and time.monotonic() < deadline:  # fmt: skip
                time.sleep(0.5)
    finally:
        server.stop()
    assert row["status"] == "done", row
    jobs = ran(dask_client, start, "ident-job-")
    assert jobs and all(r["worker"] != victim for r in jobs)  # run again, elsewhere
    assert len({r["key"] for r in ran(dask_client, start, "ident-log-")}) >= 4
    local = _without_cluster(tmp_path, panda_logs)
    assert local["status"] == "done", local
    assert np.array_equal(row["estimate"]["values"], local["estimate"]["values"])
    assert np.array_equal(row["estimate"]["std"], local["estimate"]["std"])


def test_the_setting_picks_the_runner(tmp_path, monkeypatch):
    from pydantic import ValidationError

    from ident_service import cluster
    from ident_service.jobs import JobRunner
    from ident_service.storage import Storage

    storage = Storage(tmp_path, f"sqlite:///{tmp_path / 'db.sqlite3'}")
    try:
        assert type(cluster.make_runner(storage, Settings(data_dir=tmp_path))) is JobRunner
        monkeypatch.setenv("IDENT_DASK_SCHEDULER", "tcp://127.0.0.1:9")
        runner = cluster.make_runner(storage, Settings(data_dir=tmp_path))
        assert isinstance(runner, cluster.DaskRunner) and runner.address == "tcp://127.0.0.1:9"
        monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
        outcome = runner.dask.submit(len, "nothing listens there").result(timeout=30)
        assert outcome["status"] == "failed" and outcome["error_type"] == "ClusterUnavailable"
        assert "tcp://127.0.0.1:9 cannot be reached" in outcome["error"]
        runner.shutdown()
    finally:
        storage.close()
    monkeypatch.setenv("IDENT_DASK_SCHEDULER", "")
    assert Settings(data_dir=tmp_path).dask_scheduler is None
    with pytest.raises(ValidationError, match="tcp://HOST:PORT"):
        Settings(data_dir=tmp_path, dask_scheduler="localhost:8786")
