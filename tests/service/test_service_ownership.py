"""Keys and ownership over a real ``ident serve`` (uvicorn): a principal sees only its own logs,
robots and estimates (another owner's answer 404 on every route), admins see all."""

from __future__ import annotations

import hashlib
import json
import os
import re
import sqlite3
import subprocess
import sys

import httpx
import pytest
from websockets.sync.client import connect

from ident.robot import datasets_dir
from tests.service.logdata import write_exciting_log
from tests.service.waiting import wait

pytestmark = pytest.mark.slow
ALICE, BOB, ROOT = "alice-key-0123456789", "bob-key-0123456789", "root-key-0123456789"
URDF = datasets_dir() / "robots" / "rpr.urdf"
#: A body or query that passes validation, per templated route, so the answer is the route's
#: own (404) rather than a 422 of its input.
INPUTS = {
    ("GET", "/logs/{log_id}/rows"): {"params": {"robot": "planar3"}},
    ("POST", "/estimates/{job_id}/predict"): {"json": {"log_id": "log-0123456789abcdef"}},
    ("POST", "/estimates/{job_id}/feedforward"): {
        "json": {"trajectory": {"kind": "paper"}, "rate": 100}
    },
}


def digest(key: str) -> str:
    return "sha256:" + hashlib.sha256(key.encode()).hexdigest()


def keys_file(tmp_path) -> str:
    path = tmp_path / "keys.json"
    path.write_text(
        json.dumps(
            [
                {"name": "alice", "key": ALICE},
                {"name": "bob", "key": digest(BOB)},  # the file need not hold the secret
                {"name": "root", "key": digest(ROOT), "admin": True},
            ]
        )
    )
    return str(path)


def client(server, key: str) -> httpx.Client:
    return httpx.Client(base_url=server.url, headers={"X-API-Key": key}, timeout=120)


def upload_log(c: httpx.Client, path) -> httpx.Response:
    return c.post("/logs", files={"file": (path.name, path.read_bytes(), "text/csv")})


def templated_routes(spec: dict) -> list[tuple[str, str]]:
    """Every operation of the OpenAPI spec whose path has a parameter."""
    return [(m.upper(), p) for p, ops in spec["paths"].items() for m in ops if "{" in p]


def concrete(path: str, ids: dict[str, str]) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: ids[m.group(1)], path)


@pytest.fixture
def server(live_server_factory, tmp_path):
    return live_server_factory(IDENT_API_KEYS_FILE=keys_file(tmp_path)).start()


def test_another_owners_resources_are_not_found_on_every_route(server, tmp_path):
    csv = write_exciting_log(tmp_path / "planar3.csv", duration=2.0)
    alice, bob, root = client(server, ALICE), client(server, BOB), client(server, ROOT)
    first = upload_log(alice, csv)
    assert first.status_code == 201
    log_id = first.json()["id"]
    assert upload_log(alice, csv).json()["id"] == log_id  # the same bytes: her same log
    robot = alice.post("/robots", files={"file": ("arm.urdf", URDF.read_bytes())},
                       data={"name": "arm"})  # fmt: skip
    assert robot.status_code == 201, robot.text
    robot_id = robot.json()["id"]
    job = alice.post("/estimates", json={"robot": "planar3", "log_ids": [log_id]})
    assert job.status_code == 202, job.text
    job = wait(alice, job.json()["id"])
    assert job["status"] == "done", job
    figure = (job["figures"] or ["wrench.png"])[0]

    # bob's lists hold none of it
    assert bob.get("/logs").json() == {"items": [], "total": 0, "next_cursor": None}
    assert bob.get("/estimates").json()["total"] == 0
    assert bob.get("/estimates", params={"robot": "arm"}).json()["total"] == 0
    sources = [r["source"] for r in bob.get("/robots").json()["items"]]
    assert "uploaded" not in sources and "builtin" in sources  # shipped robots: everyone's
    assert bob.get("/robots", params={"source": "uploaded"}).json()["total"] == 0

    # every route with an id answers 404 to bob for alice's ids (robot by id and by name)
    routes = templated_routes(alice.get("/openapi.json").json())
    assert len(routes) >= 12
    for robot_ref in (robot_id, "arm"):
        ids = {"log_id": log_id, "job_id": job["id"], "robot_id": robot_ref, "name": figure}
        for method, path in routes:
            url = concrete(path, ids)
            r = bob.request(method, url, **INPUTS.get((method, path), {}))
            assert r.status_code == 404, (method, url, r.status_code, r.text)
            assert r.json()["error"] == "NotFound"
    # the rows route with bob's key and alice's robot: the robot is not found
    own = upload_log(bob, csv)
    assert own.status_code == 201  # the same bytes: bob's own log, not alice's row
    bob_log = own.json()["id"]
    assert bob_log != log_id and alice.get(f"/logs/{bob_log}").status_code == 404
    rows = bob.get(f"/logs/{bob_log}/rows", params={"robot": robot_id})
    assert rows.status_code == 404 and robot_id in rows.json()["detail"]
    assert bob.get(f"/logs/{bob_log}/rows", params={"robot": "planar3"}).status_code == 200

    # estimates that use alice's log or robot: 404 naming it
    r = bob.post("/estimates", json={"robot": "planar3", "log_ids": [bob_log, log_id]})
    assert r.status_code == 404 and f"no log {log_id!r}" in r.json()["detail"]
    r = bob.post("/estimates", json={"robot": "planar3", "log_ids": [bob_log],
                                     "validate_log_id": log_id})  # fmt: skip
    assert r.status_code == 404 and log_id in r.json()["detail"]
    r = bob.post("/estimates", json={"robot": robot_id, "log_ids": [bob_log]})
    assert r.status_code == 404 and robot_id in r.json()["detail"]
    mine = bob.post("/estimates", json={"robot": "planar3", "log_ids": [bob_log]})
    assert mine.status_code == 202
    mine = wait(bob, mine.json()["id"])
    r = bob.post(f"/estimates/{mine['id']}/predict", json={"log_id": log_id})
    assert r.status_code == 404 and f"no log {log_id!r}" in r.json()["detail"]
    assert bob.post(f"/estimates/{mine['id']}/predict", json={"log_id": bob_log}).status_code == 200
    assert alice.get(f"/estimates/{mine['id']}").status_code == 404

    # the websocket: alice's robot is not bob's
    for key, answer in ((BOB, "error"), (ALICE, "ready")):
        with connect(f"{server.ws_url}/stream/identify?api_key={key}") as ws:
            ws.send(json.dumps({"type": "config", "robot": robot_id}))
            assert json.loads(ws.recv())["type"] == answer

    # robot names are unique per owner
    again = bob.post("/robots", files={"file": ("arm.urdf", URDF.read_bytes())},
                     data={"name": "arm"})  # fmt: skip
    assert again.status_code == 201, again.text
    assert alice.post("/robots", files={"file": ("arm.urdf", URDF.read_bytes())},
                      data={"name": "arm"}).status_code == 409  # fmt: skip
    assert bob.get("/robots/arm").json()["id"] == again.json()["id"]
    assert alice.get("/robots/arm").json()["id"] == robot_id

    # alice's resources survived bob's DELETEs, cancels and re-runs
    assert alice.get(f"/logs/{log_id}").status_code == 200
    assert alice.get(f"/robots/{robot_id}").status_code == 200
    assert alice.get(f"/estimates/{job['id']}").json()["status"] == "done"
    assert [x["id"] for x in alice.get("/logs").json()["items"]] == [log_id]

    # the admin sees both owners'
    assert {x["id"] for x in root.get("/logs").json()["items"]} == {log_id, bob_log}
    assert {x["id"] for x in root.get("/estimates").json()["items"]} == {job["id"], mine["id"]}
    assert root.get(f"/logs/{log_id}").status_code == 200
    assert root.get(f"/robots/{robot_id}").status_code == 200
    assert root.get(f"/estimates/{job['id']}/figures/{figure}").status_code == 200
    assert root.get("/robots/arm").status_code == 409  # two owners' robots of that name
    assert root.get("/robots", params={"source": "uploaded"}).json()["total"] == 2


def test_the_single_key_is_an_admin_beside_the_other_keys(live_server_factory, tmp_path):
    server = live_server_factory(IDENT_API_KEY=ROOT, IDENT_API_KEYS=f"alice:{ALICE},bob:{BOB}")
    server.start()
    csv = write_exciting_log(tmp_path / "planar3.csv", duration=1.0)
    alice, bob, root = client(server, ALICE), client(server, BOB), client(server, ROOT)
    log_id = upload_log(alice, csv).json()["id"]
    root_log = upload_log(root, csv).json()["id"]  # the admin's own row of the same bytes
    assert root_log != log_id
    assert {x["id"] for x in root.get("/logs").json()["items"]} == {log_id, root_log}
    assert [x["id"] for x in alice.get("/logs").json()["items"]] == [log_id]
    assert bob.get("/logs").json()["total"] == 0
    assert root.delete(f"/logs/{log_id}").status_code == 204  # an admin acts on all
    assert alice.get(f"/logs/{log_id}").status_code == 404
    assert root.get(f"/logs/{root_log}").status_code == 200  # the shared file stays
    assert httpx.get(f"{server.url}/logs", headers={"X-API-Key": "nope"}).status_code == 401


def test_a_malformed_keys_file_stops_the_server_with_one_error_line(tmp_path):
    path = tmp_path / "keys.yaml"
    path.write_text(f"- name: alice\n  key: {ALICE}\n- name: alice\n  key: {BOB}\n")
    command = [sys.executable, "-c", "from ident.cli import main; main()", "serve",
               "--data-dir", str(tmp_path / "data"), "--port", "1"]  # fmt: skip
    run = subprocess.run(
        command,
        env={**os.environ, "IDENT_API_KEYS_FILE": str(path)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 1, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), run.stderr
    assert "api_keys_file" in lines[0] and "'alice' is given twice" in lines[0]
    assert ALICE not in run.stderr and BOB not in run.stderr


def test_an_old_database_gets_owners_and_per_owner_unique_indexes(tmp_path):
    """A database of the previous version (unique sha256, unique robot name) opens; its rows
    have no owner: admins see them, other principals do not."""
    from fastapi.testclient import TestClient

    from ident_service.app import create_app
    from ident_service.settings import Settings

    path = tmp_path / "old.sqlite3"
    with sqlite3.connect(path) as conn:
        conn.executescript(
            """
            CREATE TABLE logs (id VARCHAR(40) PRIMARY KEY, sha256 VARCHAR(64), format VARCHAR(8),
                filename VARCHAR(255), size INTEGER, summary JSON, created_at DATETIME);
            CREATE UNIQUE INDEX ux_logs_sha256 ON logs (sha256);
            CREATE TABLE robots (id VARCHAR(40) PRIMARY KEY, name VARCHAR(200),
                urdf_sha256 VARCHAR(64), sensor JSON, gravity JSON, joint_names JSON,
                created_at DATETIME);
            CREATE UNIQUE INDEX ux_robots_name ON robots (name);
            INSERT INTO logs VALUES ('log-00000000000000aa', 'ab', 'csv', 'old.csv', 1,
                '{}', '2024-01-01 00:00:00');
            """
        )
    settings = Settings(data_dir=tmp_path / "data", database_url=f"sqlite:///{path}",
                        api_key=ROOT, api_keys=f"alice:{ALICE}")  # fmt: skip
    with TestClient(create_app(settings)) as c:
        assert c.get("/logs", headers={"X-API-Key": ROOT}).json()["total"] == 1
        assert c.get("/logs", headers={"X-API-Key": ALICE}).json()["total"] == 0
        r = c.get("/logs/log-00000000000000aa", headers={"X-API-Key": ALICE})
        assert r.status_code == 404
    with sqlite3.connect(path) as conn:
        indexes = {row[1]: row[2] for t in ("logs", "robots")
                   for row in conn.execute(f"PRAGMA index_list({t})")}  # fmt: skip
        columns = {t: {row[1] for row in conn.execute(f"PRAGMA table_info({t})")}
                   for t in ("logs", "robots", "jobs")}  # fmt: skip
    assert "ux_logs_sha256" not in indexes and "ux_robots_name" not in indexes
    assert indexes["ux_logs_owner_sha256"] == 1 and indexes["ux_robots_owner_name"] == 1
    assert all("owner_key" in names for names in columns.values())
