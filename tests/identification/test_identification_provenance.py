"""The estimate's record (issue 19, item 3): what it was made of, taken back by ``predict``,
``feedforward`` and ``export-urdf``; overrides printed; a robot of another fingerprint refused.

The logs are exact (the model's own wrench on a tilted base, a sensor below the base, upside
down), so a forgotten ``--gravity`` or ``--sensor`` would show: the base parameters change
(the tilted gravity acts in the arm's plane) and the predictions with them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.dynamics import inverse_dynamics
from ident.errors import InputError
from ident.estimation import Estimate
from ident.identification import RowSpec, identify
from ident.identification.provenance import (
    check_robot,
    row_spec_of,
    rows_record,
    rpy_of,
)
from ident.ingest import write_log
from ident.robot import RobotMount, load_robot, planar3, rpy_matrix
from ident.robot.parsed import layout_fingerprint
from tests.estimation.conftest import make_log

runner = CliRunner()
GRAVITY = "0,-9.81,0"  # a wall mount: gravity in the arm's plane
SENSOR = {"xyz": [0.0, 0.0, -0.05], "rpy": [0.0, 0.0, 3.141592653589793], "sign": -1}


def _invoke(*args: str):
    result = runner.invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return result.output


@pytest.fixture(scope="module")
def tilted(tmp_path_factory):
    """A log of planar3 on the wall, on a sensor below its base; its CLI estimate."""
    folder = tmp_path_factory.mktemp("tilted")
    mount = RobotMount.parse(sensor=SENSOR, gravity=GRAVITY)
    robot = mount.apply(planar3())
    log = make_log(robot, duration=3.0)
    write_log(log, folder / "log.csv")
    (folder / "sensor.json").write_text(json.dumps(SENSOR))
    _invoke("identify", str(folder / "log.csv"), "--robot", "planar3", "--filter", "accel",
            "--sensor", str(folder / "sensor.json"), "--gravity", GRAVITY,
            "--out", str(folder / "est.json"), "--quiet")  # fmt: skip
    return folder, robot, log


def test_the_estimate_records_robot_sensor_gravity_mapping_and_rows(tilted):
    folder, robot, _ = tilted
    est = Estimate.from_json(folder / "est.json")
    record = est.provenance
    assert record["robot"] == {"spec": "planar3", "name": "planar3",
                               "fingerprint": layout_fingerprint(planar3())}  # fmt: skip
    assert record["gravity"] == [0.0, -9.81, 0.0]
    sensor = record["sensor"]
    assert sensor["xyz"] == [0.0, 0.0, -0.05] and sensor["sign"] == -1
    assert sensor["axes"] == ["fx", "fy", "tz"]
    np.testing.assert_array_equal(sensor["rotation"], robot.sensor.rotation)  # exact
    np.testing.assert_allclose(rpy_matrix(sensor["rpy"]), robot.sensor.rotation, atol=1e-15)
    assert record["mapping"] == {}  # the defaults: nothing to repeat
    assert record["mount"] == {"sensor": SENSOR, "gravity": [0.0, -9.81, 0.0]}
    rows = record["rows"]
    assert rows["form"] == "accel" and rows["model"] == "wrench" and rows["trim_s"] == 0.0
    assert row_spec_of(rows) == RowSpec.parse("accel")
    # the JSON round trip keeps it; JSON of before the record loads with an empty one
    assert Estimate.from_json(est.to_json()).provenance == record
    old = json.loads(est.to_json())
    del old["provenance"]
    assert Estimate.from_dict(old).provenance == {}


@pytest.mark.parametrize(
    "words",
    [
        {"model": "combined"},
        {"model": "combined", "friction": "none", "armature": False},
        {"filter": "accel", "model": "torque", "friction": "viscous,offset"},
        {"filter": "butter:2:8", "zero_phase": True, "trim": 0.5, "resample": "median",
         "max_gap": 0.2},
        {"model": "gravity", "static_threshold": 0.02},
    ],
)  # fmt: skip
def test_the_recorded_row_words_give_the_same_rows_back(words):
    spec = RowSpec.parse(**words)
    assert row_spec_of(rows_record(spec, 1e-3)) == spec


def test_rpy_of_inverts_rpy_matrix():
    rng = np.random.default_rng(4)
    for rpy in [*rng.uniform(-3, 3, (20, 3)) * [1, 0.5, 1], [0.3, np.pi / 2, 0.0]]:
        np.testing.assert_allclose(rpy_matrix(rpy_of(rpy_matrix(rpy))), rpy_matrix(rpy),
                                   atol=1e-12)  # fmt: skip


def test_predict_takes_the_recorded_gravity_and_sensor(tilted):
    folder, _, log = tilted
    est, data = str(folder / "est.json"), str(folder / "log.csv")
    recorded, given = folder / "recorded.csv", folder / "given.csv"
    printed = _invoke("predict", est, data, "--out", str(recorded))
    assert "override" not in printed
    sensor = str(folder / "sensor.json")
    printed = _invoke("predict", est, data, "--robot", "planar3", "--sensor", sensor,
                      "--gravity", GRAVITY, "--out", str(given))  # fmt: skip
    assert "override" not in printed  # the same words as the record's: nothing overridden
    assert recorded.read_bytes() == given.read_bytes()  # the same numbers, every digit
    # and they are right: the measured wrench of the exact log
    values = np.loadtxt(recorded, delimiter=",", skiprows=1)[:, 1:]
    np.testing.assert_allclose(values, log.wrench, atol=1e-9 * np.abs(log.wrench).max())


def test_an_override_is_printed_and_used(tilted):
    folder, _, log = tilted
    (folder / "upright.json").write_text(json.dumps({"sign": 1}))
    out = folder / "flipped.csv"
    printed = _invoke("predict", str(folder / "est.json"), str(folder / "log.csv"),
                      "--sensor", str(folder / "upright.json"), "--out", str(out))  # fmt: skip
    assert "override: sensor sign +1 (the estimate's: -1)" in printed
    values = np.loadtxt(out, delimiter=",", skiprows=1)[:, 1:]
    np.testing.assert_allclose(values, -log.wrench, atol=1e-9 * np.abs(log.wrench).max())
    printed = runner.invoke(app, ["predict", str(folder / "est.json"), str(folder / "log.csv"),
                                  "--gravity", "0,0,-9.81", "--out", str(out)]).output  # fmt: skip
    assert "override: gravity [0, 0, -9.81] m/s² (the estimate's: [0, -9.81, 0])" in printed


def test_a_robot_of_another_fingerprint_is_an_error_naming_both(tilted):
    folder, _, _ = tilted
    for command in (["predict", str(folder / "est.json"), str(folder / "log.csv")],
                    ["feedforward", str(folder / "est.json")]):  # fmt: skip
        result = runner.invoke(app, [*command, "--robot", "rpr", "--out", str(folder / "x.csv")])
        assert result.exit_code == 1, result.output
        message = result.output
        assert "wrong robot" in message and "'planar3'" in message and "'rpr'" in message
        assert layout_fingerprint(planar3())[:12] in message
        assert layout_fingerprint(load_robot("rpr"))[:12] in message
        assert "Traceback" not in message
    est = Estimate.from_json(folder / "est.json")
    with pytest.raises(InputError, match=r"wrong robot.*'planar3'.*'rpr'"):
        check_robot(est, load_robot("rpr"))
    check_robot(est, planar3().replace(gravity=np.zeros(3)))  # the mount is not the layout


def test_feedforward_takes_the_recorded_gravity(tilted):
    folder, robot, _ = tilted
    recorded, given = folder / "ff_recorded.csv", folder / "ff_given.csv"
    _invoke("feedforward", str(folder / "est.json"), "--trajectory", "quintic:0:1:2",
            "--rate", "100", "--out", str(recorded))  # fmt: skip
    _invoke("feedforward", str(folder / "est.json"), "--robot", "planar3", "--gravity", GRAVITY,
            "--trajectory", "quintic:0:1:2", "--rate", "100", "--out", str(given))  # fmt: skip
    assert recorded.read_bytes() == given.read_bytes()
    table = np.loadtxt(recorded, delimiter=",", skiprows=1)
    q, dq, ddq, tau = (table[:, 1 + 3 * k : 4 + 3 * k] for k in range(4))
    exact = inverse_dynamics(robot, robot.nominal, q, dq, ddq)  # G^ under the wall's gravity
    np.testing.assert_allclose(tau, exact, atol=1e-9 * np.abs(exact).max())


def test_without_a_record_the_robot_must_be_given(tilted, tmp_path):
    folder, _, _ = tilted
    old = json.loads((folder / "est.json").read_text())
    del old["provenance"]
    (tmp_path / "old.json").write_text(json.dumps(old))
    result = runner.invoke(app, ["predict", str(tmp_path / "old.json"), str(folder / "log.csv"),
                                 "--out", str(tmp_path / "p.csv")])  # fmt: skip
    assert result.exit_code == 1 and "give it with --robot" in result.output


def test_the_python_api_estimate_has_the_record_too():
    robot = RobotMount.parse(gravity=GRAVITY).apply(planar3())
    est = identify([make_log(robot, duration=2.0)], robot, spec=RowSpec(form="accel"))
    assert est.provenance["gravity"] == [0.0, -9.81, 0.0]
    assert est.provenance["robot"]["fingerprint"] == layout_fingerprint(robot)
    assert "mapping" not in est.provenance  # Log objects: no mapping was used
