"""A real ``ident serve`` (uvicorn) on loopback, driven with httpx and the websockets client."""

from __future__ import annotations

import json
import signal

import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from ident import feedforward as ff
from ident.baseparams import base_parameters
from ident.ingest import read_log
from ident.robot import datasets_dir, load_robot, planar3
from tests.service.conftest import API_KEY, LiveServer
from tests.service.waiting import wait

pytestmark = pytest.mark.slow
HEADERS = {"X-API-Key": API_KEY}
MCAP = datasets_dir() / "logs" / "planar3_excitation.mcap"


def stream(server: LiveServer, rows: np.ndarray, config: dict, chunk: int = 250) -> dict:
    with connect(
        f"{server.ws_url}/stream/identify", additional_headers=HEADERS, max_size=2**24
    ) as ws:
        ws.send(json.dumps(config))
        ready = json.loads(ws.recv())
        assert ready["type"] == "ready" and ready["row_width"] == rows.shape[1]
        for i in range(0, len(rows), chunk):
            ws.send(rows[i : i + chunk].astype("<f8").tobytes())
        ws.send(json.dumps({"type": "end"}))
        messages = []
        with pytest.raises(ConnectionClosed):
            while True:
                messages.append(json.loads(ws.recv()))
        assert ws.close_code == 1000
    assert all(m["type"] == "estimate" for m in messages)
    return messages[-1]  # the answer to "end"


def test_live_server_end_to_end(live_server_factory):
    server = live_server_factory(IDENT_API_KEY=API_KEY).start()
    assert httpx.get(f"{server.url}/robots").status_code == 401  # the key is needed on the wire
    assert httpx.get(f"{server.url}/health").status_code == 200  # but not by health checks
    with httpx.Client(base_url=server.url, headers=HEADERS, timeout=60.0) as client:
        # upload the sample MCAP
        r = client.post(
            "/logs", files={"file": (MCAP.name, MCAP.read_bytes(), "application/octet-stream")}
        )
        assert r.status_code == 201, r.text
        log = r.json()
        assert log["format"] == "mcap" and log["summary"]["log"]["samples"] > 1000
        # estimate in a worker process
        r = client.post(
            "/estimates", json={"log_ids": [log["id"]], "robot": "planar3", "method": "ols"}
        )
        assert r.status_code == 202
        job = wait(client, r.json()["id"])
        assert job["status"] == "done", job["error"]
        est = job["estimate"]
        values, std = np.array(est["values"]), np.array(est["std"])
        truth = base_parameters(planar3()).values(planar3().nominal)
        assert np.all(np.abs(values - truth) < 1e-4 * np.abs(truth))  # a clean log: near exact
        # the feedforward table, as the library computes it from the same estimate
        r = client.post(
            f"/estimates/{job['id']}/feedforward",
            json={"trajectory": {"kind": "paper"}, "rate": 100, "format": "json"},
        )
        assert r.status_code == 200, r.text
        table = ff.FeedforwardTable.from_dict(r.json())
        robot = planar3()
        local = ff.feedforward_table(
            robot, ff.torque_model_from_estimate(est, robot), ff.paper_trajectory(3, rate=100.0)
        )
        np.testing.assert_allclose(table.tau_ff, local.tau_ff, rtol=0, atol=1e-12)
        true = ff.feedforward_table(
            robot,
            ff.torque_model_from_standard(robot, robot.nominal),
            ff.paper_trajectory(3, rate=100.0),
        )
        # a clean log: near the true table (its wrench, interpolated from 500 Hz onto the 1 kHz
        # joint stamps, biases beta by ~1e-5 relative, more than the residual-based std says)
        np.testing.assert_allclose(table.tau_ff, true.tau_ff, atol=1e-4 * np.abs(true.tau_ff).max())
        r = client.post(
            f"/estimates/{job['id']}/feedforward",
            json={"trajectory": {"kind": "paper"}, "rate": 100, "format": "csv"},
        )
        assert r.headers["content-type"].startswith("text/csv") and r.text.startswith("t,q_d_")
        snapshot = {
            "logs": client.get("/logs").json(),
            "job": client.get(f"/estimates/{job['id']}").json(),
        }

    # stream the same log over the websocket: the accumulated batch estimate over the stream
    # is the batch job's within its reported uncertainty, and so is RLS
    data = read_log(MCAP, robot=planar3())
    rows = np.column_stack([data.t, data.q, data.dq, data.wrench])
    final = stream(
        server,
        rows,
        {"type": "config", "robot": "planar3", "method": "ols", "report_every": 10**6},
    )
    assert final["n_samples"] == len(rows)
    assert np.all(np.abs(np.array(final["values"]) - values) <= std), (final["values"], values, std)
    np.testing.assert_allclose(final["std"], std, rtol=1e-6)
    rls = stream(
        server,
        rows,
        {"type": "config", "robot": "planar3", "method": "rls", "report_every": 1000},
    )
    assert np.all(np.abs(np.array(rls["values"]) - values) <= std)

    # protocol errors over the real socket close with a code and a reason
    with connect(f"{server.ws_url}/stream/identify", additional_headers=HEADERS) as ws:
        ws.send(json.dumps({"type": "config", "robot": "planar3"}))
        json.loads(ws.recv())
        ws.send(b"\x00" * 13)  # not whole float64 rows
        error = json.loads(ws.recv())
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv()
    assert error["code"] == 1007 and closed.value.rcvd.code == 1007
    assert "whole rows" in closed.value.rcvd.reason
    with pytest.raises(InvalidStatus) as denied:
        with connect(f"{server.ws_url}/stream/identify"):
            pass
    assert denied.value.response.status_code == 401

    # stop and start again on the same data directory: everything is still there
    server.stop()
    again = LiveServer(server.data_dir, {"IDENT_API_KEY": API_KEY}).start()
    try:
        with httpx.Client(base_url=again.url, headers=HEADERS, timeout=60.0) as client:
            assert client.get("/logs").json() == snapshot["logs"]
            assert client.get(f"/estimates/{job['id']}").json() == snapshot["job"]
            r = client.post(
                f"/estimates/{job['id']}/feedforward",
                json={"trajectory": {"kind": "paper"}, "rate": 100},
            )
            np.testing.assert_array_equal(r.json()["tau_ff"], table.tau_ff)
            assert job["figures"] and snapshot["job"]["figures"] == job["figures"]
            for name in job["figures"]:
                png = client.get(f"/estimates/{job['id']}/figures/{name}")
                assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
    finally:
        again.stop()


def test_a_job_interrupted_by_a_crash_is_marked_and_reruns(live_server_factory):
    server = live_server_factory().start()
    with httpx.Client(base_url=server.url, timeout=60.0) as client:
        log = client.post("/logs", files={"file": (MCAP.name, MCAP.read_bytes())}).json()
        job = client.post(
            "/estimates", json={"log_ids": [log["id"]], "robot": "planar3", "method": "wls"}
        ).json()
    server.proc.send_signal(signal.SIGKILL)  # a crash: no shutdown, the job was in flight
    server.proc.wait()
    server.proc = None
    again = LiveServer(server.data_dir).start()
    try:
        with httpx.Client(base_url=again.url, timeout=60.0) as client:
            row = client.get(f"/estimates/{job['id']}").json()
            assert row["status"] == "interrupted" and "rerun" in row["error"]
            assert client.get(f"/logs/{log['id']}").json() == log  # the upload survived
            assert client.post(f"/estimates/{job['id']}/rerun").status_code == 202
            done = wait(client, job["id"])
            assert done["status"] == "done" and done["attempts"] == 2
    finally:
        again.stop()


def test_concurrent_streams_do_not_share_state(live_server_factory):
    """Four sockets at once (two robots, two estimators) give what each gives alone."""
    from concurrent.futures import ThreadPoolExecutor

    from tests.service.logdata import exciting_log

    server = live_server_factory(IDENT_API_KEY=API_KEY).start()
    jobs = []
    for robot in ("planar3", "rpr"):
        log = exciting_log(load_robot(robot), duration=3.0, noise=0.01, seed=2)
        rows = np.column_stack([log.t, log.q, log.dq, log.wrench])
        for estimator in ("rls", "ols"):
            jobs.append(
                (
                    rows,
                    {"type": "config", "robot": robot, "method": estimator, "report_every": 500},
                )
            )
    alone = [stream(server, rows, config) for rows, config in jobs]
    with ThreadPoolExecutor(max_workers=len(jobs)) as pool:
        together = list(pool.map(lambda job: stream(server, *job), jobs))
    for a, b in zip(alone, together, strict=True):
        assert a["n_samples"] == b["n_samples"]
        np.testing.assert_array_equal(a["values"], b["values"])  # bit for bit: no cross-talk
