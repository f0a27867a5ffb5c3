"""The mapping and mount options in the service: POST /logs, POST /estimates, the websocket,
and POST /estimates/{id}/predict, with the CLI's names and meanings."""

from __future__ import annotations

import io

import numpy as np
import pytest

from ident.baseparams import base_parameters
from ident.identification import predict_measurements
from ident.ingest import Log, WrenchStream, write_log, write_mcap_streams
from ident.robot import RobotMount, load_robot, planar3
from tests.conftest import shared_dir
from tests.ingest.ingest_helpers import joint_stream
from tests.service.logdata import exciting_log
from tests.service.waiting import wait

PANDA_MAP = "q={joint}_pos,dq={joint}_vel,tau={joint}_effort"
EXPORT_MAP = (
    "t=time,q={joint}.position,dq={joint}.velocity,ddq={joint}.acceleration,tau={joint}.effort"
)
SENSOR = {"xyz": [0.02, -0.01, -0.06], "rpy": [0.0, 0.0, 2.0], "sign": -1}
GRAVITY = [0.0, -2.899053227347741, -9.371850958322195]  # a base tilted by 0.3 rad


def _export(path, log: Log) -> bytes:
    """A joint-only CSV in the ``<joint>.position`` style of ROS exports."""
    columns, data = ["time"], [log.t[:, None]]
    for field, values in (("position", log.q), ("velocity", log.dq),
                          ("acceleration", log.ddq), ("effort", log.tau)):  # fmt: skip
        columns += [f"{j}.{field}" for j in log.joint_names]
        data.append(values)
    buffer = io.StringIO()
    np.savetxt(buffer, np.hstack(data), delimiter=",", fmt="%.17g")
    path.write_text(",".join(columns) + "\n" + buffer.getvalue())
    return path.read_bytes()


def _torque_log(robot=None, duration=3.0):
    """Joint data only (q, dq, ddq, tau) of an exciting motion, tau from the regressors."""
    from ident.regressors import joint_torque

    base = exciting_log(robot, duration=duration)
    robot = robot or planar3()
    tau = joint_torque(robot, base.q, base.dq, base.ddq) @ robot.nominal
    return base.joints_only().replace(tau=tau)


# -- POST /logs ----------------------------------------------------------------------------------


def test_the_panda_log_uploads_with_its_columns_and_keeps_them(client, tmp_path):
    source = shared_dir("realdata", "panda-gaz2019", "panda_exciting_traj1_DERIVED.csv")
    lines = source.read_text().splitlines()[:2001]  # a part, under the test upload limit
    path = tmp_path / "panda_part.csv"
    path.write_text("\n".join(lines) + "\n")
    refused = client.post("/logs", files={"file": (path.name, path.read_bytes())})
    assert refused.status_code == 422 and "--columns" in refused.json()["detail"]
    r = client.post("/logs", files={"file": (path.name, path.read_bytes())},
                    data={"columns": PANDA_MAP})  # fmt: skip
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["mapping"] == {"columns": PANDA_MAP}
    summary = body["summary"]
    assert summary["roles"]["tau"] == [f"panda_joint{i}_effort" for i in range(1, 8)]
    assert summary["log"]["joints"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert summary["log"]["samples"] == 2000 and not summary["log"]["has_wrench"]
    assert not summary["log"]["has_ddq"] and summary["log"]["has_tau"]


def test_new_words_for_the_same_bytes_replace_the_mapping_and_bad_words_are_422(client, tmp_path):
    data = _export(tmp_path / "export.csv", _torque_log(duration=0.5))
    first = client.post("/logs", files={"file": ("e.csv", data)}, data={"columns": EXPORT_MAP})
    assert first.status_code == 201, first.text
    fewer = "t=time,q={joint}.position,dq={joint}.velocity"
    again = client.post("/logs", files={"file": ("e.csv", data)}, data={"columns": fewer})
    assert again.status_code == 200 and again.json()["id"] == first.json()["id"]
    assert again.json()["mapping"] == {"columns": fewer}
    assert "tau" not in again.json()["summary"]["roles"]
    for words, text in (("q=pos", "needs exactly one of"), ("qq={joint}_x", "unknown role")):
        bad = client.post("/logs", files={"file": ("x.csv", data + b"\n")}, data={"columns": words})
        assert bad.status_code == 422 and text in bad.json()["detail"]
    bad = client.post("/logs", files={"file": ("x.csv", data)}, data={"time_source": "wall"})
    assert bad.status_code == 422


def test_mcap_topics_are_picked_by_type_or_named_at_upload(client, tmp_path):
    js = joint_stream(n=50)
    ws = WrenchStream(js.t, np.ones((50, 3)), ("fx", "fy", "tz"), "t")
    path = tmp_path / "franka.mcap"
    write_mcap_streams(path, js, ws, joint_topic="/franka/joint_states",
                       wrench_topic="/force_torque_sensor_broadcaster/wrench")  # fmt: skip
    r = client.post("/logs", files={"file": (path.name, path.read_bytes())})
    assert r.status_code == 201, r.text
    roles = r.json()["summary"]["roles"]
    assert roles["joint_topic"] == "/franka/joint_states" and roles["problem"] is None
    named = client.post("/logs", files={"file": (path.name, path.read_bytes())},
                        data={"wrench_topic": "/nowhere"})  # fmt: skip
    assert named.status_code == 422 and "/nowhere" in named.json()["detail"]


# -- POST /estimates and predict -------------------------------------------------------------------


@pytest.fixture(scope="module")
def mounted_job(tmp_path_factory):
    """A tilted, offset, flipped sensor's log identified with the mount options."""
    from fastapi.testclient import TestClient

    from ident_service.app import create_app
    from ident_service.settings import Settings

    root = tmp_path_factory.mktemp("mount")
    robot = RobotMount.parse(sensor=SENSOR, gravity=GRAVITY).apply(load_robot("rpr"))
    log = exciting_log(robot, duration=3.0)
    path = root / "tilted.csv"
    write_log(log, path)
    with TestClient(create_app(Settings(data_dir=root / "data"))) as client:
        log_id = client.post("/logs", files={"file": (path.name, path.read_bytes())}).json()["id"]
        request = {"log_ids": [log_id], "robot": "rpr", "method": "ols", "form": "accel",
                   "report": False, "sensor": SENSOR, "gravity": GRAVITY}  # fmt: skip
        job = client.post("/estimates", json=request)
        assert job.status_code == 202, job.text
        job = wait(client, job.json()["id"])
        yield client, job, log_id, log, robot


def test_estimates_take_the_mount_options(mounted_job):
    client, job, log_id, _, robot = mounted_job
    assert job["status"] == "done", job["error"]
    truth = base_parameters(robot).values(robot.nominal)
    scale = np.abs(truth).max()  # measured 3e-15 of the largest
    np.testing.assert_allclose(job["estimate"]["values"], truth, rtol=0, atol=1e-13 * scale)
    fitted = max(job["estimate"]["diagnostics"]["residual_rms"])
    plain = client.post("/estimates", json={"log_ids": [log_id], "robot": "rpr", "method": "ols",
                                            "form": "accel", "report": False})  # fmt: skip
    plain = wait(client, plain.json()["id"])  # the default mount does not fit the data
    assert max(plain["estimate"]["diagnostics"]["residual_rms"]) > 1e6 * max(fitted, 1e-12)
    bad = client.post("/estimates", json={"log_ids": [log_id], "robot": "rpr",
                                          "sensor_frame": "tool"})  # fmt: skip
    assert bad.status_code == 422 and "moves with joint" in bad.json()["detail"]
    bad = client.post("/estimates", json={"log_ids": [log_id], "robot": "rpr",
                                          "columns": "q=nothing"})  # fmt: skip
    assert bad.status_code == 422 and "needs exactly one of" in bad.json()["detail"]


def test_predict_returns_the_prediction_with_the_jobs_mount(mounted_job):
    client, job, log_id, log, robot = mounted_job
    r = client.post(f"/estimates/{job['id']}/predict", json={"log_id": log_id})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    lines = r.text.splitlines()
    assert lines[0] == "t,fx,fy,fz,tx,ty,tz" and len(lines) == log.n_samples + 1
    data = np.loadtxt(io.StringIO(r.text), delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 0], log.t)
    scale = np.abs(log.wrench).max()
    np.testing.assert_allclose(data[:, 1:], log.wrench, atol=1e-14 * scale)  # measured 6e-16
    as_json = client.post(f"/estimates/{job['id']}/predict",
                          json={"log_id": log_id, "format": "json"}).json()  # fmt: skip
    assert as_json["names"] == ["fx", "fy", "fz", "tx", "ty", "tz"]
    assert as_json["accelerations"] == "log"
    np.testing.assert_array_equal(np.array(as_json["values"]), data[:, 1:])
    # the same through the library
    from ident.estimation import Estimate

    lib = predict_measurements(Estimate.from_dict(job["estimate"]), robot, log)
    np.testing.assert_array_equal(lib.values, data[:, 1:])
    # --filter as in `ident predict`: the model low-passed forward and backward
    body = {"log_id": log_id, "format": "json", "filter": "butter:4:5"}
    low = client.post(f"/estimates/{job['id']}/predict", json=body)
    assert low.status_code == 200, low.text
    lib_low = predict_measurements(
        Estimate.from_dict(job["estimate"]), robot, log, filter="butter:4:5"
    )
    np.testing.assert_array_equal(np.array(low.json()["values"]), lib_low.values)
    assert np.abs(lib_low.values - lib.values).max() > 1e-3 * scale  # it did filter
    # a mount of the request replaces the job's: another sensor, another prediction
    other = client.post(f"/estimates/{job['id']}/predict",
                        json={"log_id": log_id, "sensor": {"sign": 1}})  # fmt: skip
    data2 = np.loadtxt(io.StringIO(other.text), delimiter=",", skiprows=1)
    np.testing.assert_allclose(data2[:, 1:], -data[:, 1:], atol=1e-12 * scale)


def test_predict_refuses_what_does_not_fit(mounted_job, monkeypatch):
    client, job, log_id, _, _ = mounted_job
    url = f"/estimates/{job['id']}/predict"
    assert client.post(url, json={"log_id": "log-0000000000000000"}).status_code == 404
    r = client.post(url, json={"log_id": log_id, "robot": "planar3"})
    assert r.status_code == 422 and "wrong robot" in r.json()["detail"]
    r = client.post(url, json={"log_id": log_id, "derivative_window": -1})
    assert r.status_code == 422
    r = client.post(url, json={"log_id": log_id, "filter": "butter:4:9000"})
    assert r.status_code == 422 and "Nyquist" in r.json()["detail"], r.text
    settings = client.app.state.settings
    monkeypatch.setattr(
        settings, "limits", settings.limits.model_copy(update={"max_request_rows": 100})
    )
    r = client.post(url, json={"log_id": log_id})
    assert r.status_code == 422 and "more than the 100 rows" in r.json()["detail"]
    assert client.post("/estimates/est-0000000000000000/predict",
                       json={"log_id": log_id}).status_code == 404  # fmt: skip


def test_joint_only_uploads_serve_the_torque_model_and_predictions(client, tmp_path):
    log = _torque_log(duration=3.0)
    data = _export(tmp_path / "torques.csv", log)
    log_id = client.post("/logs", files={"file": ("t.csv", data)},
                         data={"columns": EXPORT_MAP}).json()["id"]  # fmt: skip
    request = {"log_ids": [log_id], "robot": "planar3", "method": "ols", "model": "torque",
               "form": "accel", "report": False, "friction": "none",
               "armature": False}  # fmt: skip  # the rigid-body torques of a simulation
    job = client.post("/estimates", json=request)
    job = wait(client, job.json()["id"])
    assert job["status"] == "done", job["error"]
    truth = base_parameters(planar3(), "torque").values(planar3().nominal)
    scale = np.abs(truth).max()  # measured 2e-15 of the largest
    np.testing.assert_allclose(job["estimate"]["values"], truth, rtol=0, atol=1e-13 * scale)
    wrench = client.post("/estimates", json={"log_ids": [log_id], "robot": "planar3",
                                             "form": "accel", "report": False})  # fmt: skip
    wrench = wait(client, wrench.json()["id"])
    assert wrench["status"] == "failed" and "joint data only" in wrench["error"]
    pred = client.post(f"/estimates/{job['id']}/predict", json={"log_id": log_id})
    header = pred.text.splitlines()[0]
    assert header == "t,tau_joint1,tau_joint2,tau_joint3"
    values = np.loadtxt(io.StringIO(pred.text), delimiter=",", skiprows=1)[:, 1:]
    np.testing.assert_allclose(values, log.tau, atol=1e-14 * np.abs(log.tau).max())  # 5e-16


# -- the websocket ---------------------------------------------------------------------------------


def test_the_websocket_takes_the_mount_options(client):
    robot = RobotMount.parse(sensor={**SENSOR, "axes": ["fx", "fy", "tz"]},
                             gravity=GRAVITY).apply(planar3())  # fmt: skip
    log = exciting_log(robot, duration=3.0)
    config = {"type": "config", "robot": "planar3", "method": "ols", "filter": "none",
              "report_every": 10**6, "sensor": SENSOR, "gravity": GRAVITY}  # fmt: skip
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json(config)
        ready = ws.receive_json()
        assert ready["type"] == "ready" and ready["axes"] == ["fx", "fy", "tz"]
        rows = np.column_stack([log.t, log.q, log.dq, log.ddq, log.wrench])
        ws.send_bytes(rows.astype("<f8").tobytes())
        ws.send_json({"type": "end"})
        final = ws.receive_json()
    truth = base_parameters(robot).values(robot.nominal)
    np.testing.assert_allclose(final["values"], truth, rtol=0, atol=1e-11 * np.abs(truth).max())
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json({**config, "sensor_frame": "base"})
        error = ws.receive_json()
    assert error["code"] == 4400 and "frame" in error["detail"]
