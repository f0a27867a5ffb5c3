"""The gravity model end to end: ``ident simulate --postures``, ``ident identify --model
gravity --log-gravity``, ``POST /estimates`` with ``log_gravity`` and the websocket's
``model: gravity``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from ident.baseparams import base_parameters
from ident.cli import app
from ident.robot import planar3
from ident_service.app import create_app
from ident_service.settings import Settings
from tests.service.waiting import wait

TILT = "0,2.9,-9.37"  # about 17 degrees about x
SIDE = "2.9,0,-9.37"


@pytest.fixture(scope="module")
def postures(tmp_path_factory):
    """planar3 posture logs, noise-free, on a base tilted two ways (held 0.05 s, moves between)."""
    root = tmp_path_factory.mktemp("postures")
    runner = CliRunner()
    paths = []
    for i, g in enumerate((TILT, SIDE)):
        path = root / f"postures{i}.csv"
        args = ["simulate", "--robot", "planar3", "--postures", "8", "--hold", "0.05",
                "--move", "0.05", "--gravity", g, "--seed", str(i), "--out", str(path)]  # fmt: skip
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
        assert "8 postures" in result.output
        paths.append(path)
    return paths


def true_gravity_values(*gravities):
    robot = planar3()
    vectors = [np.array([float(v) for v in g.split(",")]) for g in gravities]
    return base_parameters(robot, "gravity", gravities=vectors).values(robot.nominal)


def test_identify_model_gravity_with_a_gravity_per_log(postures, tmp_path):
    out = tmp_path / "est.json"
    args = ["identify", *map(str, postures), "--robot", "planar3", "--model", "gravity",
            "--method", "ols", "--log-gravity", TILT, "--log-gravity", SIDE,
            "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "static samples (every |dq| < 0.01 rad/s)" in result.output
    est = json.loads(out.read_text())
    assert est["model"] == "gravity" and len(est["values"]) == 4
    np.testing.assert_allclose(est["values"], true_gravity_values(TILT, SIDE), rtol=1e-9)
    assert est["options"]["log_gravity"][1] == [2.9, 0.0, -9.37]
    # one gravity for the run (--gravity) and a level base: nothing to identify, one line
    level = CliRunner().invoke(app, [*args[:7], "--out", str(out)])
    assert level.exit_code == 1 and level.output.startswith("error:")
    assert "tilted base" in level.output and len(level.output.strip().splitlines()) == 1
    wrong = CliRunner().invoke(app, [*args[:-4], "--out", str(out)])  # one --log-gravity
    assert wrong.exit_code == 1 and "once per log" in wrong.output


def test_estimates_and_stream_take_the_gravity_model(postures, tmp_path):
    from ident.ingest.dispatch import read_log

    with TestClient(create_app(Settings(data_dir=tmp_path / "data"))) as client:
        ids = [
            client.post("/logs", files={"file": (p.name, p.read_bytes())}).json()["id"]
            for p in postures
        ]
        request = {"log_ids": ids, "robot": "planar3", "method": "ols", "model": "gravity",
                   "log_gravity": [[0, 2.9, -9.37], [2.9, 0, -9.37]], "report": False}  # fmt: skip
        r = client.post("/estimates", json=request)
        assert r.status_code == 202, r.text
        job = wait(client, r.json()["id"])
        assert job["status"] == "done", job["error"]
        np.testing.assert_allclose(
            job["estimate"]["values"], true_gravity_values(TILT, SIDE), rtol=1e-9
        )
        bad = client.post("/estimates", json={**request, "log_gravity": [[0, 0, -9.81]]})
        assert bad.status_code == 422 and "one per log" in bad.text

        log = read_log(postures[0])
        rows = np.column_stack([log.t, log.q, log.dq, log.wrench])
        first = {"type": "config", "robot": "planar3", "method": "ols", "model": "gravity",
                 "gravity": [0, 2.9, -9.37], "report_every": 100000}  # fmt: skip
        with client.websocket_connect("/stream/identify") as ws:
            ws.send_json(first)
            ready = ws.receive_json()
            assert ready["type"] == "ready" and ready["row_width"] == 10
            ws.send_bytes(rows.astype("<f8").tobytes())
            ws.send_json({"type": "end"})
            final = ws.receive_json()
        # one tilt: the total mass and the first moments seen under it (4 here too)
        np.testing.assert_allclose(final["values"], true_gravity_values(TILT), rtol=1e-9)
        with client.websocket_connect("/stream/identify") as ws:
            ws.send_json({**first, "gravity": None})  # level: nothing identifiable
            error = ws.receive_json()
        assert error["type"] == "error" and "tilted base" in error["detail"]
