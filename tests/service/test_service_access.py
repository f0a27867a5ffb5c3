"""Access for operators and browsers: health and docs without the key, offline docs, CORS,
``Location`` on created resources, ``IDENT_HOST``/``IDENT_PORT`` for ``ident serve``."""

from __future__ import annotations

import json
import re

import httpx
import pytest
from fastapi.testclient import TestClient

from ident.robot import datasets_dir
from ident_service.app import create_app
from ident_service.settings import Settings
from tests.service.conftest import API_KEY, free_port
from tests.service.waiting import wait

UI = "http://ui.example"
KEY = {"X-API-Key": API_KEY}


@pytest.fixture
def cors_client(tmp_path):
    settings = Settings(data_dir=tmp_path / "cors", api_key=API_KEY, cors_origins=[UI])
    with TestClient(create_app(settings)) as c:
        yield c


def test_docs_are_served_with_their_assets_and_no_cdn(keyed_client):
    page = keyed_client.get("/docs")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert not re.findall(r"https?://", page.text), "the page must not load from the network"
    assets = re.findall(r'(?:src|href)="([^"]+)"', page.text)
    assert {a.rsplit("/", 1)[-1] for a in assets} >= {"swagger-ui-bundle.js", "swagger-ui.css"}
    for asset in assets:
        r = keyed_client.get(asset)  # without the key: public with the docs
        assert r.status_code == 200, asset
        assert r.content, asset
    js = keyed_client.get(next(a for a in assets if a.endswith(".js"))).text
    assert "SwaggerUIBundle" in js  # the real Swagger UI, not a placeholder
    assert "/openapi.json" in page.text
    assert keyed_client.get("/redoc").status_code == 401  # not offered (a CDN page): unknown
    assert keyed_client.get("/redoc", headers=KEY).status_code == 404


def test_the_docs_assets_folder_is_not_a_way_around_the_key(keyed_client):
    for path in ("/docs-assets/../robots", "/docs-assets/%2e%2e/robots", "/docs-assets"):
        r = keyed_client.get(path)
        assert r.status_code in (401, 404), (path, r.status_code)
        assert "robots" not in r.text or r.status_code != 200


def test_a_preflight_of_an_allowed_origin_needs_no_key_and_others_get_no_grant(cors_client):
    ask = {"Access-Control-Request-Method": "POST", "Access-Control-Request-Headers": "x-api-key"}
    ok = cors_client.options("/estimates", headers={"Origin": UI, **ask})
    assert ok.status_code == 200
    assert ok.headers["access-control-allow-origin"] == UI
    assert "x-api-key" in ok.headers["access-control-allow-headers"].lower()
    other = cors_client.options("/estimates", headers={"Origin": "http://evil.example", **ask})
    assert other.status_code == 400
    assert "access-control-allow-origin" not in other.headers
    # the real request still needs the key, and carries the grant and the exposed Location
    denied = cors_client.get("/robots", headers={"Origin": UI})
    assert denied.status_code == 401
    r = cors_client.get("/robots", headers={"Origin": UI, **KEY})
    assert r.status_code == 200 and r.headers["access-control-allow-origin"] == UI
    assert "location" in r.headers["access-control-expose-headers"].lower()


def test_without_cors_origins_there_is_no_grant(keyed_client):
    r = keyed_client.get("/robots", headers={"Origin": UI, **KEY})
    assert r.status_code == 200 and "access-control-allow-origin" not in r.headers


def test_cors_origins_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("IDENT_CORS_ORIGINS", f"{UI}, http://two.example")
    assert Settings(data_dir=tmp_path).cors_origins == [UI, "http://two.example"]
    monkeypatch.setenv("IDENT_CORS_ORIGINS", json.dumps(["*"]))
    assert Settings(data_dir=tmp_path).cors_origins == ["*"]
    monkeypatch.setenv("IDENT_PUBLIC_HEALTH", "0")
    assert Settings(data_dir=tmp_path).public_health is False


def test_created_and_accepted_resources_say_where_they_are(client, tmp_path):
    log = datasets_dir() / "logs" / "planar3_excitation.csv"
    with log.open("rb") as fh:
        up = client.post("/logs", files={"file": ("planar3.csv", fh, "text/csv")})
    assert up.status_code == 201
    assert up.headers["location"] == f"/logs/{up.json()['id']}"
    assert client.get(up.headers["location"]).json()["id"] == up.json()["id"]
    with log.open("rb") as fh:  # the same bytes again: 200, the same place
        again = client.post("/logs", files={"file": ("planar3.csv", fh, "text/csv")})
    assert again.status_code == 200 and again.headers["location"] == up.headers["location"]

    job = client.post("/estimates", json={"log_ids": [up.json()["id"]], "robot": "planar3"})
    assert job.status_code == 202
    assert job.headers["location"] == f"/estimates/{job.json()['id']}"
    done = wait(client, job.json()["id"])
    assert done["status"] == "done", done

    estimate = json.dumps(done["estimate"])
    imported = client.post(
        "/estimates/import", files={"file": ("e.json", estimate, "application/json")}
    )
    assert imported.status_code == 201
    assert imported.headers["location"] == f"/estimates/{imported.json()['id']}"

    urdf = tmp_path / "arm.urdf"
    urdf.write_bytes((datasets_dir() / "robots" / "rpr.urdf").read_bytes())
    with urdf.open("rb") as fh:
        robot = client.post("/robots", files={"file": ("arm.urdf", fh, "application/xml")})
    assert robot.status_code == 201, robot.text
    assert robot.headers["location"] == f"/robots/{robot.json()['id']}"
    assert client.get(robot.headers["location"]).status_code == 200


def test_serve_takes_its_host_and_port_from_the_environment(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    port = free_port()
    env = {**os.environ, "IDENT_HOST": "127.0.0.1", "IDENT_PORT": str(port),
           "IDENT_DATA_DIR": str(tmp_path / "env-data")}  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-c", "from ident.cli import main; main()", "serve", "--log-level",
         "warning"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            try:
                r = httpx.get(f"http://127.0.0.1:{port}/health", timeout=1.0)
                break
            except httpx.HTTPError:
                assert time.monotonic() < deadline, "ident serve did not listen on IDENT_PORT"
                time.sleep(0.1)
        assert r.status_code == 200 and r.json()["version"]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)


def test_health_is_ready_when_the_database_answers_and_the_runner_runs(client):
    r = client.get("/health")
    assert r.status_code == 200
    assert r.json()["status"] == "ok" and r.json()["checks"] == {"database": "ok", "workers": "ok"}
    assert client.get("/health/live").json()["status"] == "ok"


def test_health_is_503_naming_the_check_that_fails(client, tmp_path):
    from sqlalchemy import create_engine

    storage = client.app.state.storage
    working = storage.engine
    storage.engine = create_engine(f"sqlite:///{tmp_path}/no/such/folder/db.sqlite3")
    try:
        r = client.get("/health")
        assert r.status_code == 503
        body = r.json()
        assert body["status"] == "unavailable" and body["checks"]["workers"] == "ok"
        assert body["checks"]["database"].startswith("OperationalError")
        assert client.get("/health/live").status_code == 200  # alive, not ready
    finally:
        storage.engine = working
    client.app.state.runner.shutdown()
    r = client.get("/health")
    assert r.status_code == 503 and r.json()["checks"] == {
        "database": "ok",
        "workers": "the job runner is stopped",
    }
