"""The lifecycle of the service's resources: delete (and cascade), cancel, progress, filters
and cursor paging, robot names; cancel and delete over a real uvicorn server."""

from __future__ import annotations

import time

import httpx
import pytest
from fastapi.testclient import TestClient

from ident.robot import datasets_dir, load_robot
from ident_service.app import create_app
from ident_service.settings import Settings
from tests.service.logdata import write_exciting_log
from tests.service.waiting import wait

RPR = (datasets_dir() / "robots" / "rpr.urdf").read_bytes()


@pytest.fixture
def env(tmp_path):
    settings = Settings(data_dir=tmp_path / "data", test_hooks=True, heartbeat_s=0.5)
    with TestClient(create_app(settings)) as client:
        yield client, settings, tmp_path


def upload_log(client, tmp_path, name="x.csv", duration=1.0) -> dict:
    csv = write_exciting_log(tmp_path / name, duration=duration)
    r = client.post("/logs", files={"file": (name, csv.read_bytes())})
    assert r.status_code == 201, r.text
    return r.json()


def start(client, log_id: str, robot: str = "planar3", **options) -> dict:
    body = {"log_ids": [log_id], "robot": robot, "form": "accel", "report": False}
    r = client.post("/estimates", json={**body, "options": options})
    assert r.status_code == 202, r.text
    return r.json()


def blob_files(settings, suffix: str) -> list:
    return list((settings.data_dir / "blobs").rglob(f"*{suffix}"))


# -- delete ----------------------------------------------------------------------------------


def test_delete_a_log_removes_its_row_and_file(env):
    client, settings, tmp_path = env
    log = upload_log(client, tmp_path)
    assert len(blob_files(settings, ".csv")) == 1
    assert client.delete(f"/logs/{log['id']}").status_code == 204
    assert client.get(f"/logs/{log['id']}").status_code == 404
    assert client.delete(f"/logs/{log['id']}").status_code == 404
    assert blob_files(settings, ".csv") == []
    again = upload_log(client, tmp_path)  # the same bytes again: a new log, its file back
    assert again["id"] != log["id"] and len(blob_files(settings, ".csv")) == 1


def test_a_log_an_estimate_uses_is_409_unless_cascade(env):
    client, settings, tmp_path = env
    log = upload_log(client, tmp_path)
    held_out = upload_log(client, tmp_path, "y.csv", duration=1.2)
    job = start(client, log["id"])
    assert wait(client, job["id"])["status"] == "done"
    body = {"log_ids": [log["id"]], "robot": "planar3", "form": "accel"}
    r = client.post("/estimates", json={**body, "validate_log_id": held_out["id"]})
    assert r.status_code == 202, r.text
    validating = wait(client, r.json()["id"])
    for used, users in ((log, {job["id"], validating["id"]}), (held_out, {validating["id"]})):
        r = client.delete(f"/logs/{used['id']}")
        assert r.status_code == 409, r.text
        assert all(u in r.json()["detail"] for u in users) and "cascade=true" in r.json()["detail"]
    assert settings.data_dir.joinpath("jobs", validating["id"]).is_dir()  # its figures
    assert client.delete(f"/logs/{held_out['id']}", params={"cascade": True}).status_code == 204
    assert client.get(f"/estimates/{validating['id']}").status_code == 404
    assert not settings.data_dir.joinpath("jobs", validating["id"]).exists()
    assert client.get(f"/estimates/{job['id']}").status_code == 200  # not a user of held_out
    assert client.delete(f"/logs/{log['id']}", params={"cascade": "true"}).status_code == 204
    assert client.get("/estimates").json()["total"] == 0 and blob_files(settings, ".csv") == []


def test_delete_an_estimate(env):
    client, _settings, tmp_path = env
    job = start(client, upload_log(client, tmp_path)["id"])
    wait(client, job["id"])
    assert client.delete(f"/estimates/{job['id']}").status_code == 204
    assert client.get(f"/estimates/{job['id']}").status_code == 404
    assert client.delete(f"/estimates/{job['id']}").status_code == 404
    assert client.delete("/estimates/est-0000000000000000").status_code == 404


def test_shipped_robots_cannot_be_deleted(env):
    client, _, _ = env
    for robot_id in ("planar3", "panda"):
        r = client.delete(f"/robots/{robot_id}")
        assert r.status_code == 409 and "cannot be deleted" in r.json()["detail"], r.text
    assert client.delete("/robots/no-such-robot").status_code == 404


def test_an_uploaded_robot_is_deleted_with_its_urdf_when_no_robot_shares_it(env):
    client, settings, _tmp_path = env
    one = client.post("/robots", files={"file": ("r.urdf", RPR)}, data={"name": "one"}).json()
    two = client.post("/robots", files={"file": ("r.urdf", RPR)}, data={"name": "two"}).json()
    assert len(blob_files(settings, ".urdf")) == 1  # one file, by content, for both rows
    assert client.delete(f"/robots/{one['id']}").status_code == 204
    assert len(blob_files(settings, ".urdf")) == 1  # still two's
    assert client.get(f"/robots/{two['id']}").status_code == 200
    assert client.delete("/robots/two").status_code == 204  # by name
    assert blob_files(settings, ".urdf") == [] and client.get("/robots/two").status_code == 404


def test_a_robot_an_estimate_uses_is_409_unless_cascade(env):
    client, _settings, tmp_path = env
    robot = client.post("/robots", files={"file": ("r.urdf", RPR)}, data={"name": "arm"}).json()
    csv = write_exciting_log(tmp_path / "rpr.csv", load_robot("rpr"), duration=1.0)
    log = client.post("/logs", files={"file": ("rpr.csv", csv.read_bytes())}).json()
    job = start(client, log["id"], robot="arm")
    assert job["request"]["robot"] == robot["id"]  # the name, recorded as the id
    wait(client, job["id"])
    r = client.delete(f"/robots/{robot['id']}")
    assert r.status_code == 409 and job["id"] in r.json()["detail"]
    assert client.delete("/robots/arm?cascade=true").status_code == 204
    assert client.get(f"/estimates/{job['id']}").status_code == 404
    assert client.get(f"/logs/{log['id']}").status_code == 200


# -- names -------------------------------------------------------------------------------------


def test_robot_names_are_unique_and_stand_for_the_id(env):
    client, _, _ = env
    first = client.post("/robots", files={"file": ("r.urdf", RPR)}, data={"name": "cell-7"})
    assert first.status_code == 201
    dup = client.post("/robots", files={"file": ("r.urdf", RPR)}, data={"name": "cell-7"})
    assert dup.status_code == 409 and first.json()["id"] in dup.json()["detail"]
    shipped = client.post("/robots", files={"file": ("r.urdf", RPR)}, data={"name": "planar3"})
    assert shipped.status_code == 409 and "builtin" in shipped.json()["detail"]
    id_like = client.post(
        "/robots", files={"file": ("r.urdf", RPR)}, data={"name": "rob-0123456789abcdef"}
    )
    assert id_like.status_code == 422
    assert client.get("/robots/cell-7").json() == first.json()
    assert client.get("/robots", params={"source": "uploaded"}).json()["total"] == 1


# -- filters and paging ------------------------------------------------------------------------


def walk(client, path: str, **params) -> list[dict]:
    """Every item of a list, page by page along next_cursor."""
    items, cursor = [], None
    for _ in range(100):
        page = client.get(path, params={**params, **({"cursor": cursor} if cursor else {})})
        assert page.status_code == 200, page.text
        body = page.json()
        items += body["items"]
        cursor = body["next_cursor"]
        if cursor is None:
            return items
    raise AssertionError("no end of pages")


def test_cursor_paging_of_every_list(env):
    client, _, tmp_path = env
    logs = [upload_log(client, tmp_path, f"l{k}.csv", duration=1.0 + 0.1 * k) for k in range(3)]
    paged = walk(client, "/logs", limit=2)
    assert [x["id"] for x in paged] == [x["id"] for x in reversed(logs)]  # newest first
    assert client.get("/logs", params={"limit": 3}).json()["next_cursor"] is None
    assert client.get("/logs", params={"format": "mcap"}).json()["total"] == 0
    jobs = [start(client, logs[0]["id"]) for _ in range(3)]
    for job in jobs:
        wait(client, job["id"])
    assert [x["id"] for x in walk(client, "/estimates", limit=1)] == [
        j["id"] for j in reversed(jobs)
    ]
    robots = client.get("/robots", params={"limit": 1000}).json()
    assert [x["id"] for x in walk(client, "/robots", limit=2)] == [x["id"] for x in robots["items"]]
    assert len(robots["items"]) == robots["total"]
    assert (
        client.get("/robots", params={"limit": 2, "offset": 1}).json()["items"]
        == (robots["items"][1:3])
    )
    bad = client.get("/logs", params={"cursor": walk_cursor(client, "/estimates")})
    assert bad.status_code == 422 and "cursor" in bad.json()["detail"]
    assert client.get("/logs", params={"cursor": "nonsense"}).status_code == 422
    both = client.get("/logs", params={"cursor": walk_cursor(client, "/logs"), "offset": 1})
    assert both.status_code == 422


def walk_cursor(client, path: str) -> str:
    return client.get(path, params={"limit": 1}).json()["next_cursor"]


def test_status_and_robot_filters_of_estimates(env):
    client, _, tmp_path = env
    log = upload_log(client, tmp_path)
    ok = start(client, log["id"])
    bad = start(client, log["id"], test_hook="exit")  # its worker dies: failed
    for job in (ok, bad):
        wait(client, job["id"])
    failed = client.get("/estimates", params={"status": "failed"})
    assert failed.status_code == 200, failed.text  # was 422: unknown query parameter
    assert [x["id"] for x in failed.json()["items"]] == [bad["id"]]
    assert client.get("/estimates", params={"status": "done"}).json()["total"] == 1
    assert client.get("/estimates", params={"status": "cancelled"}).json()["total"] == 0
    assert client.get("/estimates", params={"status": "nonsense"}).status_code == 422
    assert client.get("/estimates", params={"robot": "planar3"}).json()["total"] == 2
    assert client.get("/estimates", params={"robot": "panda"}).json()["total"] == 0


# -- cancel and progress (TestClient) ----------------------------------------------------------


def test_cancel_a_queued_and_a_running_job(env):
    client, _settings, tmp_path = env
    log = upload_log(client, tmp_path)
    gate = tmp_path / "gate"  # never created: the first job runs until cancelled
    running = start(client, log["id"], test_hook=f"wait:{gate}")
    queued = start(client, log["id"])  # behind it, on the single worker
    assert queued["progress"] == {"stage": "queued", "fraction": 0.0}
    seen = wait(client, running["id"], timeout=60, statuses=("running",))
    deadline = time.monotonic() + 30
    while seen["progress"]["stage"] == "queued" and time.monotonic() < deadline:
        seen = client.get(f"/estimates/{running['id']}").json()
    assert seen["progress"] == {"stage": "reading", "fraction": 0.05}
    r = client.post(f"/estimates/{queued['id']}/cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled", r.text
    r = client.post(f"/estimates/{running['id']}/cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled", r.text
    assert r.json()["progress"]["stage"] == "reading"  # where it stopped
    assert client.app.state.runner.wait(timeout=30)  # the worker stopped, the queue is empty
    time.sleep(1.0)
    never = client.get(f"/estimates/{queued['id']}").json()
    assert never["status"] == "cancelled" and never["started_at"] is None
    assert client.get(f"/estimates/{running['id']}").json()["status"] == "cancelled"
    assert client.post(f"/estimates/{running['id']}/cancel").status_code == 409
    r = client.post(f"/estimates/{queued['id']}/rerun")  # a cancelled job runs again
    assert r.status_code == 202, r.text
    done = wait(client, queued["id"])
    assert done["status"] == "done" and done["progress"] == {"stage": "done", "fraction": 1.0}
    r = client.post(f"/estimates/{queued['id']}/cancel")
    assert r.status_code == 409 and "done" in r.json()["detail"]
    assert client.post("/estimates/est-0000000000000000/cancel").status_code == 404


# -- over a real uvicorn -------------------------------------------------------------------------


def test_cancel_and_delete_over_a_live_server(live_server_factory, tmp_path):
    server = live_server_factory(IDENT_TEST_HOOKS="1").start()
    gate = tmp_path / "gate"
    csv = write_exciting_log(tmp_path / "x.csv", duration=1.0)
    with httpx.Client(base_url=server.url, timeout=60.0) as client:
        log = client.post("/logs", files={"file": ("x.csv", csv.read_bytes())}).json()
        slow = start(client, log["id"], test_hook=f"wait:{gate}")
        wait(client, slow["id"], timeout=120, statuses=("running",))
        t0 = time.monotonic()
        r = client.post(f"/estimates/{slow['id']}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelled", r.text
        # the worker was stopped: the next job runs (on a new worker) and finishes
        nxt = start(client, log["id"])
        assert wait(client, nxt["id"], timeout=120)["status"] == "done"
        assert time.monotonic() - t0 < 110
        assert client.get(f"/estimates/{slow['id']}").json()["status"] == "cancelled"
        running = start(client, log["id"], test_hook=f"wait:{gate}")
        wait(client, running["id"], timeout=120, statuses=("running",))
        r = client.delete(f"/logs/{log['id']}")
        assert r.status_code == 409 and running["id"] in r.json()["detail"]
        assert client.delete(f"/estimates/{running['id']}").status_code == 204  # cancelled first
        assert client.get(f"/estimates/{running['id']}").status_code == 404
        assert client.delete(f"/logs/{log['id']}", params={"cascade": True}).status_code == 204
        assert client.get("/estimates").json()["total"] == 0
        assert client.get("/health").json()["jobs_running"] == 0
        page = client.get("/estimates", params={"status": "cancelled"})
        assert page.status_code == 200 and page.json()["items"] == []


# -- checks at submission ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"robot": "rpr"}, "missing"),  # joints of another robot
        ({"model": "torque", "friction": "none", "armature": False}, "tau"),
        ({"model": "combined"}, "tau"),
    ],
)
def test_a_job_the_logs_cannot_serve_is_422_at_submission(env, body, message):
    client, _, tmp_path = env
    log = upload_log(client, tmp_path)  # planar3's joints and axes, ddq, no tau
    request = {"log_ids": [log["id"]], "robot": "planar3", "form": "accel", **body}
    r = client.post("/estimates", json=request)
    assert r.status_code == 422, r.text
    assert log["id"] in r.json()["detail"] and message in r.json()["detail"]
    assert client.get("/estimates").json()["total"] == 0  # nothing was queued


def test_a_log_without_accelerations_is_422_for_the_accel_form(env):
    client, _, tmp_path = env
    csv = write_exciting_log(tmp_path / "tau.csv", duration=1.0, torques=True)  # no ddq
    log = client.post("/logs", files={"file": ("tau.csv", csv.read_bytes())}).json()
    r = client.post(
        "/estimates", json={"log_ids": [log["id"]], "robot": "planar3", "form": "accel"}
    )
    assert r.status_code == 422 and "accelerations" in r.json()["detail"], r.text
    ok = client.post("/estimates", json={"log_ids": [log["id"]], "robot": "planar3"})
    assert ok.status_code == 202, ok.text  # the filtered form needs no ddq
