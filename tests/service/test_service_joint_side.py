"""Friction, armature, resample and max_gap in the service: the websocket and POST /estimates.

The words and their meanings are the CLI's (``RowSpec.parse`` reads them for every front end);
what the identification refuses (friction or armature with the wrench model, resampling a
stream) is a 422 on POST /estimates and a 4400 close on the websocket.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from ident.baseparams import base_parameters
from ident.dynamics import base_wrench_value
from ident.identification import RowSpec, identify
from ident.identification.jointside import dahl_shape
from ident.ingest import Log
from ident.ingest.csv import write_csv
from ident.regressors import sensor_wrench
from ident.robot import planar3
from ident_service.app import create_app
from ident_service.settings import Settings
from tests.estimation.conftest import excitation, make_log
from tests.service.conftest import API_KEY
from tests.service.waiting import wait as _wait

HEADERS = {"X-API-Key": API_KEY}
FRICTION = "viscous,coulomb:dahl:0.002,offset"


def _friction_log():
    """planar3, noise-free, with viscous, Dahl Coulomb and offset friction and armature."""
    robot = planar3()
    log = make_log(robot, duration=8.0)
    shape, _ = dahl_shape(log.q, log.dq, 0.002, None)
    fv, fc, fo = np.array([0.3, 0.2, 0.1]), np.array([0.5, 0.4, 0.3]), np.array([0.05, -0.1, 0.2])
    ia = np.array([0.0, 0.1, 0.05])  # Ia1 folds into Izz1 on a planar arm
    tau = log.tau + fv * log.dq + fc * shape + fo + ia * log.ddq
    truth = {f"{p}{j + 1}": v for p, vals in (("fv", fv), ("fc", fc), ("fo", fo), ("Ia", ia))
             for j, v in enumerate(vals)}  # fmt: skip
    return log.replace(tau=tau, ddq=None), truth


def _closed(ws):
    """The error message and the close frame of a socket the server closes."""
    error = json.loads(ws.recv())
    with pytest.raises(ConnectionClosed) as closed:
        ws.recv()
    return error, closed.value.rcvd


@pytest.mark.slow
def test_websocket_friction_and_armature_over_a_real_server(live_server_factory):
    server = live_server_factory(IDENT_API_KEY=API_KEY).start()
    url = f"{server.ws_url}/stream/identify"
    log, truth = _friction_log()
    robot = planar3()
    words = {"model": "combined", "friction": FRICTION, "armature": True}
    batch = identify([log], robot, method="ols", spec=RowSpec(**words))
    rows = np.column_stack([log.t, log.q, log.dq, log.tau, log.wrench])
    config = {"type": "config", "robot": "planar3", "method": "ols", "report_every": 10**6,
              **words}  # fmt: skip
    with connect(url, additional_headers=HEADERS, max_size=2**24) as ws:
        ws.send(json.dumps(config))
        ready = json.loads(ws.recv())
        assert ready["type"] == "ready" and ready["names"] == list(batch.names)
        assert ready["columns"][7:10] == ["tau_joint1", "tau_joint2", "tau_joint3"]
        assert ready["row_width"] == rows.shape[1] and ready["groups"][-1] == "tau_joint3"
        for i in range(0, len(rows), 500):
            ws.send(rows[i : i + 500].astype("<f8").tobytes())
        ws.send(json.dumps({"type": "end"}))
        final = json.loads(ws.recv())
    # the stream's rows are the batch's: the same estimate, and the simulated joint side
    np.testing.assert_allclose(final["values"], batch.values, rtol=1e-9, atol=1e-12)
    names = list(final["names"])
    for name, value in truth.items():
        if name in names:
            assert abs(final["values"][names.index(name)] - value) <= 1e-6 * max(abs(value), 0.1)
    assert "Ia1" not in names and "Ia2" in names and "fc3" in names
    assert len(final["prediction_error"]["rms"]) == len(ready["groups"])

    # the torque model streams joint data only: t, q, dq, tau
    with connect(url, additional_headers=HEADERS, max_size=2**24) as ws:
        ws.send(json.dumps({**config, "model": "torque"}))
        ready = json.loads(ws.recv())
        assert ready["columns"][-1] == "tau_joint3" and ready["axes"] == []
        ws.send(np.column_stack([log.t, log.q, log.dq, log.tau]).astype("<f8").tobytes())
        ws.send(json.dumps({"type": "end"}))
        torque = json.loads(ws.recv())
    alone = identify([log], robot, method="ols", spec=RowSpec(**{**words, "model": "torque"}))
    np.testing.assert_allclose(torque["values"], alone.values, rtol=1e-9, atol=1e-12)

    # refused at configuration time, with the reason: 4400
    for bad, text in [
        ({"friction": "viscous"}, "base wrench does not see"),
        ({"armature": True}, "base wrench does not see"),
        ({"model": "torque", "resample": "median"}, "needs the whole log"),
        ({"model": "torque", "friction": "stiction"}, "friction terms are"),
    ]:
        with connect(url, additional_headers=HEADERS) as ws:
            ws.send(json.dumps({"type": "config", "robot": "planar3", **bad}))
            error, close = _closed(ws)
        assert error["code"] == 4400 and close.code == 4400, (bad, error)
        assert text in close.reason, (bad, close.reason)


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    """A TestClient with an uploaded planar3 CSV of irregular stamps (jittered 1 kHz)."""
    root = tmp_path_factory.mktemp("joint-side")
    robot = planar3()
    rng = np.random.default_rng(5)
    t = np.sort(np.arange(6000) * 1e-3 + rng.uniform(0.0, 0.6e-3, 6000))
    q, dq, ddq = excitation(robot.n_joints, t)
    wrench = sensor_wrench(robot, base_wrench_value(robot, robot.nominal, q, dq, ddq))
    log = Log(t=t, q=q, dq=dq, wrench=wrench, joint_names=robot.joint_names,
              axes=robot.sensor.axes)  # fmt: skip
    path = root / "irregular.csv"
    write_csv(log, path)
    with TestClient(create_app(Settings(data_dir=root / "data"))) as c:
        log_id = c.post("/logs", files={"file": (path.name, path.read_bytes())}).json()["id"]
        yield c, log_id


@pytest.mark.parametrize(
    ("words", "text"),
    [
        ({"friction": "viscous"}, "base wrench does not see"),
        ({"armature": True}, "base wrench does not see"),
        ({"model": "torque", "friction": "stiction"}, "friction terms are"),
        ({"model": "torque", "resample": "cubic"}, "resample"),
        ({"model": "torque", "max_gap": -1.0}, "max_gap"),
        ({"trim": -1.0}, "trim"),
    ],
)
def test_post_estimates_refuses_what_the_rows_cannot_do(env, words, text):
    client, log_id = env
    before = client.get("/estimates").json()["total"]
    r = client.post("/estimates", json={"log_ids": [log_id], "robot": "planar3", **words})
    assert r.status_code == 422, r.text
    assert text in r.json()["detail"]
    assert client.get("/estimates").json()["total"] == before  # no job was queued


def test_post_estimates_resamples_an_irregular_log(env):
    client, log_id = env
    body = {"log_ids": [log_id], "robot": "planar3", "method": "ols", "report": False}
    plain = _wait(client, client.post("/estimates", json={**body, "resample": "none"}).json()["id"])
    assert plain["status"] == "failed" and "--resample median" in plain["error"]
    auto = _wait(client, client.post("/estimates", json=body).json()["id"])  # the default
    assert auto["status"] == "done" and auto["estimate"]["options"]["resample"] == "auto"
    r = client.post("/estimates", json={**body, "resample": "median", "max_gap": 0.01})
    assert r.status_code == 202, r.text
    job = _wait(client, r.json()["id"])
    assert job["status"] == "done", job["error"]
    assert job["estimate"]["options"]["resample"] == "median"
    assert job["estimate"]["options"]["max_gap_s"] == 0.01
    truth = base_parameters(planar3()).values(planar3().nominal)
    err = np.abs(np.array(job["estimate"]["values"]) - truth) / np.abs(truth).max()
    assert err.max() <= 3e-5, err  # interpolation over the jitter: measured 2.3e-6


def test_post_estimates_takes_trim_as_the_cli_does(env):
    client, log_id = env
    body = {"log_ids": [log_id], "robot": "planar3", "method": "ols", "report": False,
            "resample": "median"}  # fmt: skip
    jobs = [_wait(client, client.post("/estimates", json={**body, **extra}).json()["id"])
            for extra in ({}, {"trim": 0.5})]  # fmt: skip
    assert [job["status"] for job in jobs] == ["done", "done"], [j["error"] for j in jobs]
    default, trimmed = (job["estimate"] for job in jobs)
    assert default["options"]["trim_s"] is None and trimmed["options"]["trim_s"] == 0.5
    assert default["values"] != trimmed["values"]  # other rows: the trim reached them
