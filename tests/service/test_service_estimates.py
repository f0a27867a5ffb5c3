"""/estimates: jobs in worker processes, results, re-runs, imports; the feedforward endpoint."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from fastapi.testclient import TestClient

from ident import feedforward as ff
from ident.baseparams import base_parameters
from ident.estimation.estimate import Estimate
from ident.robot import planar3
from ident.robot.urdf import to_pinocchio
from ident_service.app import create_app
from ident_service.settings import Settings
from tests.service.logdata import write_exciting_log
from tests.service.waiting import wait


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    root = tmp_path_factory.mktemp("estimates")
    logs = {
        "exact": write_exciting_log(root / "exact.csv", duration=3.0),
        "noisy": write_exciting_log(root / "noisy.csv", duration=6.0, noise=0.02, seed=3),
        "torques": write_exciting_log(root / "torques.csv", duration=6.0, torques=True),
    }
    with TestClient(create_app(Settings(data_dir=root / "data"))) as c:
        ids = {
            k: c.post("/logs", files={"file": (p.name, p.read_bytes())}).json()["id"]
            for k, p in logs.items()
        }
        yield c, ids


def true_beta():
    robot = planar3()
    return base_parameters(robot).values(robot.nominal)


def test_estimate_job_recovers_the_exact_parameters(env):
    client, ids = env
    r = client.post(
        "/estimates",
        json={
            "log_ids": [ids["exact"]],
            "robot": "planar3",
            "method": "ols",
            "form": "accel",
            "report": False,
        },
    )
    assert r.status_code == 202
    job = r.json()
    assert job["status"] in ("queued", "running") and job["estimate"] is None
    job = wait(client, job["id"])
    assert job["status"] == "done", job["error"]
    est = job["estimate"]
    assert est["format"] and est["method"] == "ols" and est["robot"] == "planar3"
    np.testing.assert_allclose(est["values"], true_beta(), rtol=1e-9)
    assert Estimate.from_dict(est).expressions[0] == "Izz3"  # the same JSON as ident identify
    assert job["started_at"] and job["finished_at"] and job["duration_s"] > 0
    listed = client.get("/estimates").json()
    assert job["id"] in [j["id"] for j in listed["items"]]


def test_filtered_wls_estimate_and_feedforward_within_uncertainty(env):
    client, ids = env
    job = wait(
        client,
        client.post(
            "/estimates", json={"log_ids": [ids["noisy"]], "robot": "planar3", "method": "wls"}
        ).json()["id"],
    )
    assert job["status"] == "done", job["error"]
    est = job["estimate"]
    z = (np.array(est["values"]) - true_beta()) / np.array(est["std"])
    assert np.all(np.abs(z) < 4.5), z
    r = client.post(
        f"/estimates/{job['id']}/feedforward", json={"trajectory": {"kind": "paper"}, "rate": 100}
    )
    assert r.status_code == 200, r.text
    table = ff.FeedforwardTable.from_dict(r.json())
    robot = planar3()
    true = ff.feedforward_table(
        robot,
        ff.torque_model_from_standard(robot, robot.nominal),
        ff.paper_trajectory(3, rate=100.0),
    )
    moving = table.tau_ff_std > 1e-6
    zt = (table.tau_ff - true.tau_ff)[moving] / table.tau_ff_std[moving]
    assert np.percentile(np.abs(zt), 99) < 4.0 and np.abs(zt).max() < 6.0
    assert np.abs(table.tau_ff - true.tau_ff).max() < 0.05 * np.abs(true.tau_ff).max()


def test_feedforward_of_true_parameters_equals_rnea_via_the_api(env):
    client, _ = env
    robot = planar3()
    bp = base_parameters(robot)
    estimate = Estimate(
        robot="planar3",
        robot_name="planar3",
        joint_names=robot.joint_names,
        axes=robot.sensor.axes,
        model="wrench",
        names=[f"beta{j + 1}" for j in range(bp.n_base)],
        expressions=bp.names,
        values=bp.values(robot.nominal),
        std=np.zeros(bp.n_base),
        covariance=None,
        method="true",
        known=dict(robot.known),
        base_matrix=bp.matrix,
    )
    r = client.post("/estimates/import", files={"file": ("e.json", estimate.to_json())})
    assert r.status_code == 201, r.text
    job_id = r.json()["id"]
    assert r.json()["status"] == "done"
    for fmt in ("json", "csv"):
        r = client.post(
            f"/estimates/{job_id}/feedforward",
            json={"trajectory": {"kind": "paper"}, "rate": 250, "format": fmt},
        )
        assert r.status_code == 200, r.text
        if fmt == "json":
            table = r.json()
            q, dq, ddq = (np.array(table[k]) for k in ("q_d", "dq_d", "ddq_d"))
            tau = np.array(table["tau_ff"])
        else:
            assert r.headers["content-type"].startswith("text/csv")
            lines = r.text.strip().splitlines()
            cols = lines[0].split(",")
            data = np.loadtxt(lines[1:], delimiter=",")
            q, dq, ddq, tau = (
                data[:, [cols.index(f"{p}_{j}") for j in robot.joint_names]]
                for p in ("q_d", "dq_d", "ddq_d", "tau_ff")
            )
        model = to_pinocchio(robot)
        data_ = model.createData()
        ref = np.array([pin.rnea(model, data_, q[k], dq[k], ddq[k]) for k in range(len(q))])
        assert len(q) == 3001 and np.abs(ref).max() > 1
        np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-9)


def test_feedforward_refuses_when_alpha_cannot_be_deduced(env):
    client, _ = env
    robot = planar3().replace(sensor=planar3().sensor.replace(axes=("fx", "fy")))
    bp = base_parameters(robot)
    estimate = Estimate(
        robot="planar3",
        robot_name="planar3",
        joint_names=robot.joint_names,
        axes=("fx", "fy"),
        model="wrench",
        names=[f"beta{j + 1}" for j in range(bp.n_base)],
        expressions=bp.names,
        values=bp.values(robot.nominal),
        std=np.zeros(bp.n_base),
        covariance=None,
        method="ols",
        known=dict(robot.known),
    )
    job_id = client.post(
        "/estimates/import", files={"file": ("e.json", estimate.to_json())}
    ).json()["id"]
    r = client.post(f"/estimates/{job_id}/feedforward", json={"trajectory": {"kind": "paper"}})
    assert r.status_code == 422
    assert r.json()["error"] == "FeedforwardError" and "cannot be deduced" in r.json()["detail"]


def imported_true_estimate(client) -> str:
    """The job id of planar3's true base parameters, imported as an estimate."""
    robot = planar3()
    bp = base_parameters(robot)
    estimate = Estimate(
        robot="planar3",
        robot_name="planar3",
        joint_names=robot.joint_names,
        axes=robot.sensor.axes,
        model="wrench",
        names=[f"beta{j + 1}" for j in range(6)],
        expressions=bp.names,
        values=bp.values(robot.nominal),
        std=np.zeros(6),
        covariance=None,
        method="true",
        known=dict(robot.known),
    )
    r = client.post("/estimates/import", files={"file": ("e.json", estimate.to_json())})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_feedforward_trajectories_and_bad_requests(env):
    client, _ = env
    job_id = imported_true_estimate(client)
    url = f"/estimates/{job_id}/feedforward"
    quintic = {"kind": "quintic", "q0": [0, 0, 0], "q1": [1, -1, 0.5], "duration": 2.0}
    r = client.post(url, json={"trajectory": quintic, "rate": 50})
    assert r.status_code == 200 and len(r.json()["t"]) == 101
    exact = ff.quintic_trajectory([0, 0, 0], [1, -1, 0.5], 2.0, rate=50.0)
    table = {"kind": "table", "t": exact.t.tolist(), "q": exact.q.tolist()}
    r2 = client.post(url, json={"trajectory": table})
    assert r2.status_code == 200
    np.testing.assert_allclose(r2.json()["tau_ff"], r.json()["tau_ff"], atol=1e-5)
    bad = [
        ({"trajectory": {**quintic, "q1": [1, 1]}}, 422, "q1 has 2 values"),
        ({"trajectory": "quintic:0:1"}, 422, "quintic:Q0:Q1:DURATION"),
        ({"trajectory": {**quintic, "q0": [0, 0], "q1": [1, 1]}}, 422, "joints"),
        ({"trajectory": {**quintic, "duration": -1}}, 422, None),
        ({"trajectory": {"kind": "table", "t": [0, 1, 2], "q": [[0, 0, 0]] * 3}}, 422, "6 samples"),
        ({"trajectory": {"kind": "table", "t": [0, 1], "q": [[0, 0, 0], [1, 1]]}}, 422, "rows"),
        ({"trajectory": {"kind": "paper"}, "rate": 1e5}, 422, "rows"),
        ({"trajectory": {"kind": "spiral"}}, 422, None),
        ({"trajectory": {"kind": "paper"}, "robot": "panda"}, 422, None),
    ]
    for body, status, message in bad:
        r = client.post(url, json=body)
        assert r.status_code == status, (body, r.text)
        if message:
            assert message in r.json()["detail"] or message in json.dumps(r.json()), r.text
    assert (
        client.post(
            "/estimates/est-0123456789abcdef/feedforward", json={"trajectory": {"kind": "paper"}}
        ).status_code
        == 404
    )


def test_unknown_and_invalid_requests(env):
    client, ids = env
    cases = [
        ({"log_ids": ["log-0123456789abcdef"], "robot": "planar3"}, 404, "no log"),
        ({"log_ids": [ids["exact"]], "robot": "nope"}, 404, "unknown robot"),
        ({"log_ids": [], "robot": "planar3"}, 422, None),
        ({"log_ids": [ids["exact"]], "robot": "planar3", "method": "magic"}, 422, None),
        ({"log_ids": [ids["exact"]], "robot": "planar3", "filter": "../etc"}, 422, None),
        ({"log_ids": [ids["exact"]], "robot": "planar3", "known": {"m1": "NaN"}}, 422, None),
        ({"log_ids": [ids["exact"]], "robot": "planar3", "surprise": 1}, 422, None),
    ]
    before = client.get("/estimates").json()["total"]
    for body, status, message in cases:
        r = client.post("/estimates", json=body)
        assert r.status_code == status, (body, r.text)
        if message:
            assert message in r.json()["detail"]
    assert client.get("/estimates").json()["total"] == before  # nothing was queued
    assert client.get("/estimates/est-0123456789abcdef").status_code == 404
    assert client.get("/estimates/not-an-id").status_code == 422
    assert client.post("/estimates/est-0123456789abcdef/rerun").status_code == 404


def test_a_failing_job_records_why_and_can_be_rerun(env):
    client, ids = env
    body = {"log_ids": [ids["exact"]], "robot": "panda", "report": False}
    early = client.post("/estimates", json=body)  # the log's summary: refused at submission
    assert early.status_code == 422 and "joints" in early.json()["detail"], early.text
    # a mapping of the request's own is not the summary's reading: checked by the worker
    r = client.post("/estimates", json={**body, "columns": {"t": "t"}})
    assert r.status_code == 202, r.text
    job = wait(client, r.json()["id"])
    assert job["status"] == "failed" and job["error_type"]
    assert "joint" in job["error"].lower()
    assert "/blobs/" not in job["error"]  # server paths are scrubbed
    r = client.post(f"/estimates/{job['id']}/rerun")
    assert r.status_code == 202
    again = wait(client, job["id"])
    assert again["status"] == "failed" and again["attempts"] == 2
    r = client.post(f"/estimates/{job['id']}/feedforward", json={"trajectory": {"kind": "paper"}})
    assert r.status_code == 409 and "failed" in r.json()["detail"]


def test_import_refuses_garbage(env):
    client, _ = env
    before = client.get("/estimates").json()["total"]
    for content in (b"\xff\xfe", b"{not json", b'{"format": "something else"}', b"[1, 2]"):
        r = client.post("/estimates/import", files={"file": ("e.json", content)})
        assert r.status_code == 422, r.text
        assert r.json()["detail"]
    assert client.get("/estimates").json()["total"] == before


def test_report_figures_and_validation(env):
    client, ids = env
    request = {
        "log_ids": [ids["exact"]],
        "robot": "planar3",
        "form": "accel",
        "validate_log_id": ids["noisy"],
    }
    job = wait(client, client.post("/estimates", json=request).json()["id"])
    assert job["status"] == "done", job["error"]
    assert {"estimates.png", "validation.png", "residuals.png"} <= set(job["figures"])
    assert job["estimate"]["diagnostics"]["validation"]["log"] == ids["noisy"]
    for name in job["figures"]:
        r = client.get(f"/estimates/{job['id']}/figures/{name}")
        assert r.status_code == 200 and r.content.startswith(b"\x89PNG")
    assert client.get(f"/estimates/{job['id']}/figures/nope.png").status_code == 404
    assert client.get(f"/estimates/{job['id']}/figures/..%2Fident.sqlite3").status_code in (
        404,
        422,
    )


def test_nan_in_json_requests_is_422(env):
    client, ids = env
    body = f'{{"log_ids": ["{ids["exact"]}"], "robot": "planar3", "options": {{"noise_var": NaN}}}}'
    r = client.post("/estimates", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422
    quintic = (
        '{"trajectory": {"kind": "quintic", "q0": [0, 0, NaN], "q1": [1, 1, 1], "duration": 1}}'
    )
    headers = {"content-type": "application/json"}
    job_id = imported_true_estimate(client)
    r = client.post(f"/estimates/{job_id}/feedforward", content=quintic, headers=headers)
    assert r.status_code == 422 and "finite" in r.text, r.text
    # a job not there is a 404 before the body is read, whatever the body holds
    r = client.post("/estimates/est-0123456789abcdef/feedforward", content=quintic, headers=headers)
    assert r.status_code == 404, r.text


@pytest.mark.slow
def test_feedforward_from_a_simulated_closed_loop_log_is_within_its_uncertainty(env, tmp_path):
    """The simulator's PD+ run with noisy sensors -> upload -> WLS -> table vs the true one."""
    from ident.ingest import write_log
    from ident.simulate.experiments import excitation_run
    from ident.simulate.sensors import SensorModel

    client, _ = env
    robot = planar3()
    sensors = SensorModel(wrench_noise=[0.5, 0.5, 0.02], encoder_resolution=1e-5, seed=4)
    log = excitation_run(robot, duration=8.0, sensors=sensors).log
    path = tmp_path / "closed_loop.mcap"
    write_log(log, path)
    log_id = client.post("/logs", files={"file": (path.name, path.read_bytes())}).json()["id"]
    job = wait(
        client,
        client.post(
            "/estimates",
            json={"log_ids": [log_id], "robot": "planar3", "method": "wls", "report": False},
        ).json()["id"],
    )
    assert job["status"] == "done", job["error"]
    est = job["estimate"]
    z = (np.array(est["values"]) - true_beta()) / np.array(est["std"])
    assert np.all(np.abs(z) < 4.0), z
    r = client.post(
        f"/estimates/{job['id']}/feedforward", json={"trajectory": {"kind": "paper"}, "rate": 100}
    )
    table = ff.FeedforwardTable.from_dict(r.json())
    true = ff.feedforward_table(
        robot,
        ff.torque_model_from_standard(robot, robot.nominal),
        ff.paper_trajectory(3, rate=100.0),
    )
    moving = table.tau_ff_std > 1e-6
    zt = (table.tau_ff - true.tau_ff)[moving] / table.tau_ff_std[moving]
    assert np.abs(zt).max() < 4.0, np.abs(zt).max()


def test_the_estimate_is_the_json_of_ident_identify(env, tmp_path):
    from typer.testing import CliRunner

    from ident.cli import app as cli

    client, ids = env
    log = write_exciting_log(tmp_path / "same.csv", duration=3.0)
    out = tmp_path / "cli.json"
    result = CliRunner().invoke(
        cli,
        [
            "identify",
            str(log),
            "--robot",
            "planar3",
            "--method",
            "ols",
            "--filter",
            "accel",
            "--out",
            str(out),
            "--quiet",
        ],
    )
    assert result.exit_code == 0, result.output
    cli_json = json.loads(out.read_text())
    job = wait(
        client,
        client.post(
            "/estimates",
            json={
                "log_ids": [ids["exact"]],
                "robot": "planar3",
                "method": "ols",
                "filter": "accel",
                "report": False,
            },
        ).json()["id"],
    )
    api_json = job["estimate"]
    assert set(api_json) == set(cli_json)
    for key in (
        "format",
        "robot",
        "robot_name",
        "model",
        "names",
        "expressions",
        "axes",
        "method",
        "known",
        "columns",
        "base_matrix",
    ):
        assert api_json[key] == cli_json[key], key
    np.testing.assert_allclose(api_json["values"], cli_json["values"], rtol=1e-12)
    np.testing.assert_allclose(api_json["std"], cli_json["std"], rtol=1e-9, atol=1e-300)


def test_torque_estimate_with_friction_and_armature_names_them(env):
    """``friction`` and ``armature`` as `ident identify --friction --armature`; no ddq used."""
    client, ids = env
    r = client.post("/estimates", json={
        "log_ids": [ids["torques"]], "robot": "planar3", "method": "ols", "model": "combined",
        "friction": "viscous,offset", "armature": True, "report": False,
    })  # fmt: skip
    assert r.status_code == 202, r.text
    job = wait(client, r.json()["id"])
    assert job["status"] == "done", job["error"]
    est = job["estimate"]
    assert est["options"]["friction"] == "viscous,offset" and est["options"]["armature"]
    assert {"fv1", "fo3", "Ia2"} <= set(est["names"]) and "Ia1" not in est["names"]
    values = dict(zip(est["names"], est["values"], strict=True))
    assert max(abs(values[f"fv{j}"]) for j in (1, 2, 3)) < 1e-6  # the log has no friction
    bad = client.post("/estimates", json={
        "log_ids": [ids["exact"]], "robot": "planar3", "friction": "viscous;rm",
    })  # fmt: skip
    assert bad.status_code == 422


# -- the estimate's record (issue 19, items 3 and 4) ---------------------------------------------

WALL = [0.0, -9.81, 0.0]  # planar3 on a wall: gravity in the arm's plane
UPSIDE_DOWN = {"xyz": [0.0, 0.0, -0.05], "sign": -1}


def _cli(*args: str) -> str:
    from typer.testing import CliRunner

    from ident.cli import app as cli

    result = CliRunner().invoke(cli, list(args))
    assert result.exit_code == 0, result.output
    return result.output


@pytest.fixture(scope="module")
def wall(env, tmp_path_factory):
    """A log of planar3 on a wall on an upside-down sensor, its CLI estimate (imported) and
    the service's own job on it (the same mount words)."""
    from ident.robot import RobotMount

    client, _ = env
    folder = tmp_path_factory.mktemp("wall")
    robot = RobotMount.parse(sensor=UPSIDE_DOWN, gravity=WALL).apply(planar3())
    path = write_exciting_log(folder / "wall.csv", robot, duration=3.0)
    (folder / "sensor.json").write_text(json.dumps(UPSIDE_DOWN))
    _cli("identify", str(path), "--robot", "planar3", "--method", "ols", "--filter", "accel",
         "--sensor", str(folder / "sensor.json"), "--gravity", "0,-9.81,0",
         "--out", str(folder / "cli.json"), "--quiet")  # fmt: skip
    log_id = client.post("/logs", files={"file": (path.name, path.read_bytes())}).json()["id"]
    imported = client.post(
        "/estimates/import", files={"file": ("cli.json", (folder / "cli.json").read_bytes())}
    ).json()
    job = wait(client, client.post("/estimates", json={
        "log_ids": [log_id], "robot": "planar3", "method": "ols", "form": "accel",
        "report": False, "sensor": UPSIDE_DOWN, "gravity": WALL,
    }).json()["id"])  # fmt: skip
    assert job["status"] == "done", job["error"]
    return client, folder, log_id, imported, job


def test_the_service_estimate_records_what_the_cli_records(wall):
    client, folder, _, imported, job = wall
    cli_json = json.loads((folder / "cli.json").read_text())
    record = job["estimate"]["provenance"]
    assert record == cli_json["provenance"]  # robot, sensor, gravity, rows, mapping, mount
    assert record["gravity"] == [0.0, -9.81, 0.0] and record["sensor"]["sign"] == -1
    assert record["mount"] == {"sensor": UPSIDE_DOWN, "gravity": [0.0, -9.81, 0.0]}
    # stored and given back as it came: the import, and the job's estimate read again
    assert imported["estimate"]["provenance"] == cli_json["provenance"]
    again = client.get(f"/estimates/{job['id']}").json()["estimate"]
    assert Estimate.from_dict(again).provenance == record


def test_predict_takes_the_recorded_mount_of_an_imported_estimate(wall):
    client, folder, log_id, imported, job = wall
    recorded = folder / "recorded.csv"
    _cli("predict", str(folder / "cli.json"), str(folder / "wall.csv"), "--out", str(recorded))
    # no robot, sensor nor gravity in the request: the estimate's
    r = client.post(f"/estimates/{imported['id']}/predict", json={"log_id": log_id})
    assert r.status_code == 200, r.text
    assert "X-Ident-Overrides" not in r.headers
    assert r.text == recorded.read_text()  # the CLI's numbers, every digit
    mine = client.post(f"/estimates/{job['id']}/predict", json={"log_id": log_id})
    assert mine.text == r.text
    # an override is used and said
    flipped = client.post(f"/estimates/{imported['id']}/predict",
                          json={"log_id": log_id, "sensor": {"sign": 1}})  # fmt: skip
    assert flipped.status_code == 200, flipped.text
    assert flipped.headers["X-Ident-Overrides"] == "sensor sign +1 (the estimate's: -1)"
    a, b = (np.loadtxt(text.splitlines()[1:], delimiter=",") for text in (r.text, flipped.text))
    np.testing.assert_allclose(b[:, 1:], -a[:, 1:], rtol=0, atol=1e-12 * np.abs(a).max())
    # another robot: refused, both named
    bad = client.post(f"/estimates/{imported['id']}/predict",
                      json={"log_id": log_id, "robot": "rpr"})  # fmt: skip
    assert bad.status_code == 422
    detail = bad.json()["detail"]
    assert "wrong robot" in detail and "'planar3'" in detail and "'rpr'" in detail


def test_feedforward_takes_the_recorded_gravity(wall):
    from ident.dynamics import inverse_dynamics
    from ident.robot import RobotMount

    client, _, _, imported, _ = wall
    body = {"trajectory": {"kind": "quintic", "q0": [0, 0, 0], "q1": [1, 1, 1], "duration": 2},
            "rate": 50.0}  # fmt: skip
    r = client.post(f"/estimates/{imported['id']}/feedforward", json=body)
    assert r.status_code == 200, r.text
    table = r.json()
    robot = RobotMount.parse(gravity=WALL).apply(planar3())
    q, dq, ddq = (np.array(table[k]) for k in ("q_d", "dq_d", "ddq_d"))
    exact = inverse_dynamics(robot, robot.nominal, q, dq, ddq)  # G^ under the wall's gravity
    np.testing.assert_allclose(table["tau_ff"], exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    bad = client.post(f"/estimates/{imported['id']}/feedforward", json={**body, "robot": "rpr"})
    assert bad.status_code == 422 and "wrong robot" in bad.json()["detail"]


def test_a_two_file_log_gives_the_estimate_of_the_merged_file(env, tmp_path):
    """POST /logs with ``file`` and ``wrench``: the pair stored as its merged wide CSV (the
    same bytes as ``write_log(read_log(pair))``: the same log), estimated as `ident identify
    JOINTS --wrench WRENCH` estimates it."""
    from ident.ingest import read_log, write_log
    from ident.robot import datasets_dir

    client, _ = env
    logs = datasets_dir() / "logs"
    joints, wrench = logs / "planar3_joints.csv", logs / "planar3_wrench.csv"
    r = client.post("/logs", files={"file": (joints.name, joints.read_bytes()),
                                    "wrench": (wrench.name, wrench.read_bytes())})  # fmt: skip
    assert r.status_code == 201, r.text
    log = r.json()
    assert log["format"] == "csv" and log["filename"] == f"{joints.name}+{wrench.name}"
    assert log["summary"]["pair"] == {"joints": joints.name, "wrench": wrench.name, "mapping": {}}
    assert log["summary"]["log"]["samples"] == 6001
    merged = tmp_path / "merged.csv"
    write_log(read_log((joints, wrench)), merged)
    same = client.post("/logs", files={"file": ("merged.csv", merged.read_bytes())})
    assert same.status_code == 200 and same.json()["id"] == log["id"]  # the same bytes
    job = wait(client, client.post("/estimates", json={
        "log_ids": [log["id"]], "robot": "planar3", "method": "wls", "report": False,
    }).json()["id"])  # fmt: skip
    assert job["status"] == "done", job["error"]
    _cli("identify", str(joints), "--wrench", str(wrench), "--robot", "planar3",
         "--out", str(tmp_path / "pair.json"), "--quiet")  # fmt: skip
    cli_json = json.loads((tmp_path / "pair.json").read_text())
    assert job["estimate"]["values"] == cli_json["values"]  # every digit
    assert job["estimate"]["std"] == cli_json["std"]
    # refusals: a wrench that is not CSV, a pair that does not read
    mcap = (logs / "planar3_excitation.mcap").read_bytes()
    r = client.post("/logs", files={"file": (joints.name, joints.read_bytes()),
                                    "wrench": ("w.mcap", mcap)})  # fmt: skip
    assert r.status_code == 415 and "two CSV files" in r.json()["detail"]
    r = client.post("/logs", files={"file": (joints.name, joints.read_bytes()),
                                    "wrench": ("w.csv", b"t,a\n0,1\n")})  # fmt: skip
    assert r.status_code == 422 and "w.csv" in r.json()["detail"]
    assert "/tmp" not in r.text and "blobs" not in r.text  # no server path


@pytest.mark.parametrize(
    ("path", "body", "where"),
    [
        ("/estimates", {"robot": "planar3", "known": {"m1": "NaN"}}, "known.m1"),
        ("/estimates", {"robot": "planar3", "log_gravity": [[0, 0, "-Infinity"]]}, "log_gravity"),
        ("ff", {"trajectory": {"kind": "table", "t": [0, "NaN"], "q": [[0], [1]]}}, "t.1"),
        ("ff", {"trajectory": {"kind": "table", "t": [0, 1], "q": [[0], ["Infinity"]]}}, "q.1.0"),
        ("ff", {"trajectory": {"kind": "quintic", "q0": ["NaN"], "q1": [1], "duration": 1}}, "q0"),
    ],
)
def test_every_non_finite_number_of_a_body_is_422_naming_where(env, path, body, where):
    """JSON's NaN and Infinity (here as bare words) are refused by the bodies' schemas."""
    client, ids = env
    if path == "/estimates":
        body = {**body, "log_ids": [ids["exact"]]}
    else:
        path = f"/estimates/{imported_true_estimate(client)}/feedforward"
    text = json.dumps(body).replace('"NaN"', "NaN").replace('"Infinity"', "Infinity")
    text = text.replace('"-Infinity"', "-Infinity")
    r = client.post(path, content=text, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert "finite number" in r.text and where in r.text, r.text


def test_the_torque_models_cross_validation_through_the_http_api(env):
    """``select`` as `ident identify --select`: the default chooses and records, ``none`` keeps
    the options, another word is a 422 naming the choices."""
    client, ids = env
    base = {"log_ids": [ids["torques"]], "robot": "planar3", "model": "torque", "report": False}
    r = client.post("/estimates", json=base)
    assert r.status_code == 202, r.text
    job = wait(client, r.json()["id"])
    assert job["status"] == "done", job["error"]
    est = job["estimate"]
    record = est["diagnostics"]["selection"]
    assert est["options"]["select"] == "cv" and len(record["candidates"]) == 168
    chosen = record["candidates"][record["chosen"]]
    assert (est["options"]["friction"], est["options"]["filter"]) == (
        chosen["friction"],
        chosen["filter"],
    )
    assert est["diagnostics"]["uncertainty"]["blocks"] == 40
    r = client.post("/estimates", json={**base, "select": "none"})
    job = wait(client, r.json()["id"])
    assert job["status"] == "done", job["error"]
    assert "selection" not in job["estimate"]["diagnostics"]
    assert job["estimate"]["options"]["select"] == "none"
    bad = client.post("/estimates", json={**base, "select": "crossval"})
    assert bad.status_code == 422 and "cv" in bad.text and "none" in bad.text
