"""WS /stream/identify through TestClient: convergence, JSON and binary frames, protocol errors."""

from __future__ import annotations

import numpy as np
import pytest
from starlette.websockets import WebSocketDisconnect

from ident.baseparams import base_parameters
from ident.identification import RowSpec, identify
from ident.robot import planar3
from tests.service.logdata import exciting_log

CONFIG = {"type": "config", "robot": "planar3", "method": "rls", "report_every": 1000}


def rows_of(log):
    return np.column_stack([log.t, log.q, log.dq, log.wrench])


def closed(ws):
    """Read until the server closes; return (error message, close code, reason)."""
    error = ws.receive_json()
    assert error["type"] == "error"
    with pytest.raises(WebSocketDisconnect) as exc:
        ws.receive_json()
    return error, exc.value.code, exc.value.reason


def test_stream_converges_to_the_batch_estimate(client):
    log = exciting_log(duration=5.0, noise=0.02, seed=1)
    rows = rows_of(log)
    noise_var = 0.02**2
    batch = identify([log], planar3(), method="ols")
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json({**CONFIG, "options": {"noise_var": noise_var}})
        ready = ws.receive_json()
        assert ready["type"] == "ready" and ready["row_width"] == 10
        assert ready["columns"][:2] == ["t", "q_joint1"] and ready["columns"][-1] == "tz"
        assert ready["expressions"] == list(base_parameters(planar3()).names)
        reports = []
        for i in range(0, len(rows), 250):
            chunk = rows[i : i + 250]
            if (i // 250) % 2:
                ws.send_bytes(chunk.astype("<f8").tobytes())
            else:
                ws.send_json({"type": "samples", "rows": chunk.tolist()})
            if (i + 250) % 1000 == 0:
                reports.append(ws.receive_json())
        ws.send_json({"type": "end"})
        final = ws.receive_json()
    assert [r["n_samples"] for r in reports] == [1000 * (k + 1) for k in range(5)]
    assert final["n_samples"] == len(rows)
    values, std = np.array(final["values"]), np.array(final["std"])
    # same rows, same data: RLS without forgetting lands on the batch least-squares solution
    diff = np.abs(values - batch.values)
    assert np.all(diff < 0.2 * np.maximum(batch.std, std)), (diff, batch.std)
    truth = base_parameters(planar3()).values(planar3().nominal)
    assert np.all(np.abs(values - truth) < 5 * std)
    err = reports[-1]["prediction_error"]
    assert err["axes"] == ["fx", "fy", "tz"]
    assert np.all(np.array(err["rms"]) < 5 * 0.02)  # converged: the error is the sensor noise
    first = next(r for r in reports if r["values"] is not None)
    assert first["prediction_error"]["rms"][0] > err["rms"][0]
    assert reports[0]["values"] is not None or "starting up" in reports[0]["note"]


def test_stream_with_accelerations_and_array_messages(client):
    log = exciting_log(duration=2.0)
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json({**CONFIG, "filter": "none", "report_every": 2000})
        ready = ws.receive_json()
        assert ready["row_width"] == 13 and "ddq_joint1" in ready["columns"]
        ws.send_json(
            {
                "type": "samples",
                "t": log.t.tolist(),
                "q": log.q.tolist(),
                "dq": log.dq.tolist(),
                "ddq": log.ddq.tolist(),
                "wrench": log.wrench.tolist(),
            }
        )
        report = ws.receive_json()
    truth = base_parameters(planar3()).values(planar3().nominal)
    np.testing.assert_allclose(report["values"], truth, rtol=1e-6)


def test_report_on_demand_and_gradient_estimator(client):
    log = exciting_log(duration=3.0)
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json(
            {**CONFIG, "method": "gradient", "options": {"gain": 5.0}, "report_every": 10**6}
        )
        ws.receive_json()
        ws.send_json({"type": "report"})
        empty = ws.receive_json()
        assert empty["values"] is None and empty["n_samples"] == 0
        ws.send_bytes(rows_of(log).astype("<f8").tobytes())
        ws.send_json({"type": "report"})
        report = ws.receive_json()
        assert report["n_samples"] == 3000 and report["std"] is None
        assert all(np.isfinite(report["values"]))


@pytest.mark.parametrize(
    ("first", "code", "text"),
    [
        (b"\x00\x01", 1003, "configuration"),
        ("not json", 1007, "JSON"),
        ("[1, 2]", 1007, "object"),
        ({"type": "config", "robot": "no-such"}, 4400, "unknown robot"),
        ({"type": "config", "robot": "planar3", "method": "magic"}, 4400, "method"),
        # the key before the one contract: a clear close naming its word now
        ({"type": "config", "robot": "planar3", "estimator": "rls"}, 4400, "is now 'method'"),
        ({"type": "config", "robot": "planar3", "known": {"zz9": 1}}, 4400, "zz9"),
        ({"type": "config", "robot": "planar3", "filter": "wobble"}, 4400, "filter"),
        ({"type": "config", "robot": "planar3", "options": {"bogus": 1}}, 4400, "bogus"),
        ({"type": "config", "robot": "planar3", "report_every": 0}, 4400, "report_every"),
    ],
)
def test_bad_configuration_closes_with_a_code(client, first, code, text):
    with client.websocket_connect("/stream/identify") as ws:
        if isinstance(first, bytes):
            ws.send_bytes(first)
        elif isinstance(first, str):
            ws.send_text(first)
        else:
            ws.send_json(first)
        error, got, reason = closed(ws)
    assert got == code and error["code"] == code
    assert text in error["detail"] and reason


def sample_rows(n=20, t0=0.0):
    log = exciting_log(duration=0.001 * n)
    rows = rows_of(log)
    rows[:, 0] += t0
    return rows


@pytest.mark.parametrize(
    ("frame", "code", "text"),
    [
        (b"\x00" * 12, 1007, "whole rows"),
        ({"type": "samples", "rows": [[0.0] * 9]}, 1007, "10 values"),
        ({"type": "samples", "rows": "abc"}, 1007, "numbers"),
        ({"type": "samples", "rows": [1.0, 2.0]}, 1007, "rows must"),
        ({"type": "samples", "rows": [["a"] * 10]}, 1007, "numbers"),
        ({"type": "samples", "t": [0.0]}, 1007, "missing"),
        ({"type": "wiggle"}, 1003, "unknown message type"),
        ({"type": "config", "robot": "planar3"}, 1003, "already configured"),
        ("NaN", 1007, None),
    ],
)
def test_malformed_frames_close_with_a_code(client, frame, code, text):
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json(CONFIG)
        ws.receive_json()
        ws.send_bytes(sample_rows().astype("<f8").tobytes())
        if isinstance(frame, bytes):
            ws.send_bytes(frame)
        elif frame == "NaN":
            bad = sample_rows(t0=1.0)
            bad[5, 4] = np.nan
            ws.send_bytes(bad.astype("<f8").tobytes())
            text = "dq_joint1 is nan"
        else:
            ws.send_json(frame)
        error, got, _ = closed(ws)
    assert got == code, error
    assert text in error["detail"]


def test_times_must_increase_across_batches(client):
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json(CONFIG)
        ws.receive_json()
        ws.send_bytes(sample_rows().astype("<f8").tobytes())
        ws.send_bytes(sample_rows().astype("<f8").tobytes())  # the same times again
        error, code, _ = closed(ws)
    assert code == 1007 and "increasing" in error["detail"]


def test_nan_in_json_rows_is_refused(client):
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json(CONFIG)
        ws.receive_json()
        rows = sample_rows().tolist()
        rows[3][8] = float("inf")
        text = str(rows).replace("inf", "Infinity")
        ws.send_text(f'{{"type": "samples", "rows": {text}}}')
        error, code, _ = closed(ws)
    assert code == 1007 and "fy is inf" in error["detail"]


def test_a_stream_does_not_touch_stored_data(client):
    log_csv = "t,q_joint1\n"
    before = client.get("/logs").json()
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json(CONFIG)
        ws.receive_json()
        ws.send_text(log_csv)
        closed(ws)
    assert client.get("/logs").json() == before
    assert client.get("/health").status_code == 200


def test_stream_an_uploaded_robot(client):
    from ident.robot import datasets_dir

    urdf = (datasets_dir() / "robots" / "rpr.urdf").read_bytes()
    sensor = '{"axes": ["fx", "fy", "fz", "tx", "ty", "tz"]}'
    robot_id = client.post(
        "/robots", files={"file": ("rpr.urdf", urdf)}, data={"sensor": sensor}
    ).json()["id"]
    with client.websocket_connect("/stream/identify") as ws:
        ws.send_json({**CONFIG, "robot": robot_id})
        ready = ws.receive_json()
    assert ready["type"] == "ready" and ready["robot"] == "rpr"
    assert ready["row_width"] == 1 + 2 * 3 + 6 and "q_slide" in ready["columns"]


def test_stream_default_rows_are_the_batch_pipelines():
    assert RowSpec().form == "filtered"
