"""Hypothesis fuzz of the websocket frames and of uploads over HTTP, with positive controls.

Whatever arrives, the server answers with a result, a 4xx JSON error or a documented close code
with a reason; never a 5xx, never 1011 (an internal error), never a traceback in its log.
"""

from __future__ import annotations

import json
import logging
from collections import Counter

import numpy as np
import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from starlette.websockets import WebSocketDisconnect

from ident_service.app import create_app
from ident_service.settings import Limits, Settings
from tests.service.logdata import exciting_log

CONFIG = {"type": "config", "robot": "planar3", "method": "rls", "report_every": 10**6}
WIDTH = 10
CLOSE_CODES = {1003, 1007, 1009}
OUTCOMES: Counter = Counter()
FUZZ = settings(
    max_examples=80,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=list(HealthCheck),
)


@pytest.fixture(scope="module")
def app_client(tmp_path_factory):
    limits = Limits(max_frame_rows=500, max_frame_bytes=64_000, max_text_frame_bytes=64_000)
    settings_ = Settings(data_dir=tmp_path_factory.mktemp("fuzz") / "data", limits=limits,
                         max_upload_mb=0.25)  # fmt: skip
    with TestClient(create_app(settings_)) as client:
        yield client


def good_rows(n: int = 50, t0: float = 0.0) -> np.ndarray:
    log = exciting_log(duration=n * 1e-3)
    rows = np.column_stack([log.t, log.q, log.dq, log.wrench])
    rows[:, 0] += t0
    return rows


numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.sampled_from([1e-320, -0.0, 1e308, 5e-324]),
)
json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=20)),
    lambda inner: st.one_of(
        st.lists(inner, max_size=6), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=40,
)
row_lists = st.lists(st.lists(numbers, min_size=0, max_size=12), min_size=0, max_size=30)
samples = st.one_of(
    st.builds(lambda rows: {"type": "samples", "rows": rows}, row_lists),
    st.builds(lambda rows: {"type": "samples", "rows": rows}, json_values),
    st.fixed_dictionaries(
        {
            "type": st.just("samples"),
            "t": json_values,
            "q": json_values,
            "dq": json_values,
            "wrench": json_values,
        }
    ),
    st.dictionaries(st.sampled_from(["type", "rows", "t", "x"]), json_values, max_size=3),
    st.builds(lambda t: {"type": t}, st.text(max_size=12)),
)
frames = st.one_of(
    st.binary(max_size=2000).map(lambda b: ("bytes", b)),
    st.integers(0, 600).map(lambda n: ("bytes", good_rows(max(n, 1), 10.0)[:n].tobytes())),
    st.integers(1, 300).map(
        lambda n: ("text", json.dumps({"type": "samples", "rows": good_rows(n, 10.0).tolist()}))
    ),
    samples.map(lambda m: ("text", json.dumps(m))),
    st.text(max_size=200).map(lambda t: ("text", t)),
    st.integers(1, 3000).map(lambda d: ("text", "[" * d + "]" * d)),
)


def send_and_probe(ws, kind: str, payload) -> tuple[str, dict]:
    """Send one fuzzed frame after a valid one, then ask for a report: 'ok' or 'closed'."""
    (ws.send_bytes if kind == "bytes" else ws.send_text)(payload)
    ws.send_json({"type": "report"})
    message = ws.receive_json()
    if message["type"] == "estimate":
        return "ok", message
    assert message["type"] == "error", message
    with pytest.raises(WebSocketDisconnect) as closed:
        ws.receive_json()
    assert closed.value.code == message["code"] and closed.value.reason
    return "closed", message


@FUZZ
@given(frame=frames)
def test_fuzzed_websocket_frames_get_an_answer_or_a_close_code(app_client, frame, caplog):
    kind, payload = frame
    with caplog.at_level(logging.ERROR), app_client.websocket_connect("/stream/identify") as ws:
        ws.send_json(CONFIG)
        assert ws.receive_json()["type"] == "ready"
        ws.send_bytes(good_rows(20).tobytes())  # a valid batch first: the session has state
        outcome, message = send_and_probe(ws, kind, payload)
    OUTCOMES[outcome if outcome == "ok" else message["code"]] += 1
    if outcome == "closed":
        assert message["code"] in CLOSE_CODES, message  # never 1011
        assert message["detail"] and len(message["detail"]) <= 120
    assert "Traceback" not in caplog.text and "stream failed" not in caplog.text


def test_the_fuzz_reached_both_outcomes():
    assert OUTCOMES["ok"] >= 5 and sum(OUTCOMES[c] for c in CLOSE_CODES) >= 20, OUTCOMES


def test_websocket_positive_controls(app_client):
    for kind, payload in [
        ("bytes", good_rows(100, 10.0).tobytes()),
        ("text", json.dumps({"type": "samples", "rows": good_rows(100, 10.0).tolist()})),
    ]:
        with app_client.websocket_connect("/stream/identify") as ws:
            ws.send_json(CONFIG)
            ws.receive_json()
            ws.send_bytes(good_rows(20).tobytes())
            outcome, message = send_and_probe(ws, kind, payload)
        assert outcome == "ok" and message["n_samples"] == 120


csv_texts = st.one_of(
    st.binary(max_size=3000),
    st.builds(
        lambda header, rows: (
            ",".join(header) + "\n" + "\n".join(",".join(r) for r in rows)
        ).encode(),
        st.lists(
            st.sampled_from(["t", "q_joint1", "dq_joint1", "fx", "fy", "tz", "x", ""]), max_size=12
        ),
        st.lists(
            st.lists(
                st.sampled_from(["0", "1e308", "nan", "-inf", "a", "", "1e-320", "0.001"]),
                max_size=12,
            ),
            max_size=20,
        ),
    ),
    st.binary(max_size=2000).map(lambda b: b"\x89MCAP0\r\n" + b),
    st.binary(max_size=300).map(lambda b: b"\xef\xbb\xbft,q\n" + b),
)


@FUZZ
@given(data=csv_texts, name=st.text(max_size=40))
def test_fuzzed_uploads_get_a_json_answer(app_client, data, name):
    r = app_client.post("/logs", files={"file": (name or "x", data)})
    assert r.status_code in (200, 201, 413, 415, 422), (r.status_code, r.text[:300])
    body = r.json()
    if r.status_code >= 400:
        assert body["detail"] and body["error"] and len(body["detail"]) <= 300
        data_dir = str(app_client.app.state.settings.data_dir.parent)  # where uploads land
        assert data_dir not in body["detail"] and "Traceback" not in body["detail"]


def test_upload_positive_control(app_client, tmp_path):
    from ident.ingest import write_log

    path = tmp_path / "ok.csv"
    write_log(exciting_log(duration=0.2), path)
    r = app_client.post("/logs", files={"file": ("ok.csv", path.read_bytes())})
    assert r.status_code in (200, 201) and r.json()["summary"]["log"]["samples"] == 200
