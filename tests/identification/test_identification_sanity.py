"""Sanity checks (issue 19, item 5): units and bad logs caught, clean logs left alone.

A log in degrees identifies without an error (the bundled CSV converted to degrees: relative
std 887 %); the checks of :mod:`ident.identification.sanity` name degrees on the command line
(one ``warning:`` line each), in ``estimate.warnings`` and its JSON, in ``ident inspect
--robot`` and in the service's estimate. The clean bundled logs give no warning at all, so the
checks are not always on.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ident.errors import DataWarning
from ident.estimation.estimate import Estimate
from ident.identification import identify
from ident.identification.sanity import (
    DEGREES,
    SanityWarning,
    check_estimate,
    check_limits,
    check_log_units,
    check_speeds,
    check_velocities,
    derivative_ratios,
)
from ident.ingest import Log, read_log
from ident.robot import Joint, datasets_dir, load_robot, planar3
from tests.cli_runs import run_forked

LOGS = datasets_dir() / "logs"
CLEAN = [
    ("planar3_excitation.csv", "planar3"),
    ("planar3_excitation.mcap", "planar3"),
    (("planar3_joints.csv", "planar3_wrench.csv"), "planar3"),
    ("panda_excitation.mcap", "panda"),
]


def _path(name):
    return tuple(str(LOGS / n) for n in name) if isinstance(name, tuple) else LOGS / name


def degrees_csv(folder: Path, kinds=("q_", "dq_")) -> Path:
    """The bundled CSV with its q and dq columns (or ``kinds``) converted to degrees."""
    frame = pd.read_csv(LOGS / "planar3_excitation.csv")
    for column in frame.columns:
        if column.startswith(kinds):
            frame[column] = np.degrees(frame[column])
    path = folder / "planar3_degrees.csv"
    frame.to_csv(path, index=False, float_format="%.17g")
    return path


def codes(found) -> list[str]:
    return [w.code if isinstance(w, SanityWarning) else w["code"] for w in found]


@pytest.fixture(scope="module")
def panda_log():
    robot = load_robot("panda")
    return read_log(LOGS / "panda_excitation.mcap", robot=robot), robot


# -- the clean logs: nothing -----------------------------------------------------------------------
@pytest.mark.parametrize("name, robot", CLEAN, ids=lambda v: str(v))
def test_the_clean_bundled_logs_give_no_warning(name, robot):
    rob = load_robot(robot)
    log = read_log(_path(name), robot=rob)
    assert check_log_units(log, rob) == ()
    np.testing.assert_allclose(derivative_ratios(log.t, log.q, log.dq, log.segments), 1, atol=1e-3)
    if robot == "planar3":  # identify: no warning, none kept
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("error", DataWarning)
            est = identify([log], rob, method="wls")
        assert est.warnings == ()
        assert Estimate.from_json(est.to_json()).warnings == ()


# -- degrees, from the CLI, the estimate JSON, inspect --------------------------------------------
def test_a_log_in_degrees_warns_on_the_command_line_and_in_the_estimate(tmp_path):
    log = degrees_csv(tmp_path)
    out = tmp_path / "est.json"
    run = run_forked("identify", str(log), "--robot", "planar3", "--out", str(out), "--quiet")
    assert run.returncode == 0, run.stderr  # a warning, not an error
    assert "error:" not in run.stderr and "Traceback" not in run.stderr, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.startswith("warning: ")]
    assert any("degrees" in line for line in lines), run.stderr
    assert any("relative std above 100 %" in line for line in lines), run.stderr
    saved = json.loads(out.read_text())
    assert "degrees" in codes(saved["warnings"])
    assert "relative_std" in codes(saved["warnings"])
    assert any("degrees" in w["message"] for w in saved["warnings"])
    assert Estimate.from_dict(saved).warnings == tuple(saved["warnings"])


def test_the_clean_log_on_the_command_line_has_no_warning_line(tmp_path):
    out = tmp_path / "est.json"
    run = run_forked(
        "identify", str(LOGS / "planar3_excitation.csv"), "--robot", "planar3", "--out",
        str(out), "--quiet",
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "warning:" not in run.stderr, run.stderr
    assert json.loads(out.read_text())["warnings"] == []


def test_inspect_with_the_robot_shows_the_log_checks(tmp_path):
    log = degrees_csv(tmp_path)
    run = run_forked("inspect", str(log), "--robot", "planar3", "--json")
    assert run.returncode == 0, run.stderr
    assert "degrees" in codes(json.loads(run.stdout)["warnings"])
    assert any(
        line.startswith("warning: ") and "degrees" in line for line in run.stderr.splitlines()
    )
    clean = run_forked("inspect", str(LOGS / "planar3_excitation.csv"), "--robot", "planar3")
    assert clean.returncode == 0 and "warning:" not in clean.stderr, clean.stderr
    without = run_forked("inspect", str(log))  # no robot: no checks
    assert without.returncode == 0 and "warning:" not in without.stderr


def test_degrees_everywhere_is_named_by_the_speeds_without_limits(tmp_path):
    """q, dq and ddq all in degrees: dq agrees with d/dt q, planar3 has no position limits,
    but 98 rad/s is no arm's speed, and in radians it is."""
    log = read_log(degrees_csv(tmp_path, kinds=("q_", "dq_", "ddq_")))
    found = check_log_units(log, planar3())
    assert codes(found) == ["degrees"], found
    assert "dq in degrees?" in found[0].message


def test_only_q_in_degrees_is_named_by_the_ratio():
    log = read_log(LOGS / "planar3_excitation.mcap")
    found = check_velocities(log.replace(q=log.q * DEGREES))
    assert codes(found) == ["degrees"]
    assert "q in degrees and dq in radians?" in found[0].message
    found = check_velocities(log.replace(dq=log.dq * DEGREES))
    assert codes(found) == ["degrees"] and "dq in degrees and q in radians?" in found[0].message


def test_a_panda_log_in_degrees_is_outside_its_limits(panda_log):
    log, robot = panda_log
    deg = log.replace(q=log.q * DEGREES, dq=log.dq * DEGREES)
    limits = check_limits(deg, robot, name="panda.mcap")
    assert codes(limits) == ["degrees"]
    assert limits[0].message.startswith("panda.mcap: positions outside the joint limits")
    assert "q in degrees?" in limits[0].message
    assert codes(check_speeds(deg, robot)) == ["degrees"]
    with pytest.warns(DataWarning, match="degrees"):
        est = identify([deg], robot, method="wls")
    assert "degrees" in codes(est.warnings)


# -- the dq check is robust ------------------------------------------------------------------------
def test_noise_and_filtered_velocities_do_not_warn(panda_log):
    from scipy.signal import butter, lfilter

    log, robot = panda_log
    rng = np.random.default_rng(0)
    noisy = log.replace(
        q=log.q + rng.normal(0, 1e-3, log.q.shape), dq=log.dq + rng.normal(0, 0.05, log.q.shape)
    )
    b, a = butter(2, 2 * 20.0 * log.dt)  # 20 Hz low-pass: a lag of about 10 ms
    filtered = noisy.replace(dq=lfilter(b, a, noisy.dq, axis=0))
    for case in (noisy, filtered):
        assert check_log_units(case, robot) == ()
        ratios = derivative_ratios(case.t, case.q, case.dq, case.segments)
        np.testing.assert_allclose(ratios, 1, atol=0.02)


def test_a_static_log_is_not_judged():
    rng = np.random.default_rng(1)
    n = 2000
    log = Log(
        t=np.arange(n) * 1e-3,
        q=0.3 + rng.normal(0, 1e-4, (n, 3)),
        dq=rng.normal(0, 1e-3, (n, 3)),
    )
    assert np.isnan(derivative_ratios(log.t, log.q, log.dq, log.segments)).all()
    assert check_log_units(log, planar3()) == ()


def test_a_scale_or_sign_mismatch_is_not_called_degrees():
    log = read_log(LOGS / "planar3_excitation.mcap")
    scaled = check_velocities(log.replace(dq=log.dq * 1e-3))
    assert codes(scaled) == ["velocity_scale"] and "scale mismatch" in scaled[0].message
    flipped = log.replace(dq=log.dq * np.array([1.0, -1.0, 1.0]))
    found = check_velocities(flipped)
    assert codes(found) == ["velocity_scale"] and "joint2 (-1)" in found[0].message
    assert "sign" in found[0].message


def test_segments_are_checked_on_their_own():
    log = read_log(LOGS / "planar3_excitation.mcap")
    # a jump in q between two segments is a gap, not a velocity
    jumped = log.replace(
        q=np.vstack([log.q[:3000], log.q[3000:] + 5.0]), segments=((0, 3000), (3000, 6001))
    )
    assert check_velocities(jumped) == ()


# -- limits ----------------------------------------------------------------------------------------
def _one_joint_robot(lower, upper, velocity=np.inf):
    robot = planar3()
    joints = [j for j in robot.joints]
    joints[0] = Joint(
        name=joints[0].name, kind="revolute", parent=-1, rotation=joints[0].rotation,
        translation=joints[0].translation, axis=joints[0].axis, lower=lower, upper=upper,
        velocity=velocity,
    )  # fmt: skip
    return robot.replace(joints=tuple(joints))


def test_the_limit_margin_and_joints_without_limits():
    log = read_log(LOGS / "planar3_excitation.mcap")  # joint1 in [-0.545, 0.867]
    inside_margin = _one_joint_robot(-0.4, 0.7)  # beyond by 0.17: within 0.2 rad
    assert check_limits(log, inside_margin) == ()
    beyond = _one_joint_robot(-0.2, 0.5)  # beyond by 0.37: more than the margin
    found = check_limits(log, beyond)
    assert codes(found) == ["position_limits"] and "joint1 reaches" in found[0].message
    assert check_limits(log, planar3()) == ()  # no finite limits: skipped
    assert check_speeds(log, _one_joint_robot(-np.inf, np.inf, velocity=0.5))[0].code == (
        "velocity_limits"
    )


# -- the estimate ----------------------------------------------------------------------------------
def _estimate(values, std) -> Estimate:
    names = [f"beta{i + 1}" for i in range(len(values))]
    return Estimate(
        robot="planar3", robot_name="planar3", joint_names=("joint1",), axes=("fx",),
        model="wrench", names=names, expressions=[f"p{i}" for i in range(len(values))],
        values=values, std=std, covariance=None, method="ols",
    )  # fmt: skip


def test_a_relative_std_above_100_percent_warns():
    found = check_estimate(_estimate([1.0, 0.01, 2.0], [0.1, 0.02, 0.0]))
    assert codes(found) == ["relative_std"]
    assert "beta2 = p1 (200 %)" in found[0].message and "beta1" not in found[0].message
    assert check_estimate(_estimate([1.0, 2.0], [0.5, 1.9])) == ()  # 50 %, 95 %
    assert check_estimate(_estimate([1.0, 0.0], [np.nan, 0.0])) == ()  # no std, known


def test_a_poorly_excited_fit_carries_the_std_warning():
    """0.5 s from rest with noise on the wrench: Izz3 at more than 100 % (the same log in
    full: 1.3 %)."""
    from ident.identification import RowSpec

    log = read_log(LOGS / "planar3_excitation.csv", robot=planar3()).slice(0, 250)
    rng = np.random.default_rng(0)
    noisy = log.replace(wrench=log.wrench + rng.normal(0, 0.2, log.wrench.shape))
    with pytest.warns(DataWarning, match="relative std above 100 %"):
        est = identify([noisy], planar3(), method="wls", spec=RowSpec.parse("accel"))
    assert codes(est.warnings) == ["relative_std"]
    assert est.relative_std.max() > 100


def test_estimates_without_warnings_load_and_warnings_round_trip():
    est = _estimate([1.0], [0.1])
    data = est.to_dict()
    del data["warnings"]  # an estimate written before the checks
    assert Estimate.from_dict(data).warnings == ()
    warned = Estimate.from_dict({**est.to_dict(), "warnings": [SanityWarning("degrees", "x")]})
    assert warned.warnings == ({"code": "degrees", "message": "x"},)
    assert Estimate.from_json(warned.to_json()).warnings == warned.warnings


# -- the service -----------------------------------------------------------------------------------
def test_the_service_estimate_has_the_warnings(tmp_path):
    from fastapi.testclient import TestClient

    from ident_service.app import create_app
    from ident_service.settings import Settings
    from tests.service.waiting import wait

    log = degrees_csv(tmp_path)
    with TestClient(create_app(Settings(data_dir=tmp_path / "data"))) as client:
        log_id = client.post("/logs", files={"file": (log.name, log.read_bytes())}).json()["id"]
        job = client.post(
            "/estimates",
            json={"log_ids": [log_id], "robot": "planar3", "method": "wls", "report": False},
        ).json()
        job = wait(client, job["id"])
    assert job["status"] == "done", job["error"]
    assert "degrees" in codes(job["estimate"]["warnings"])
