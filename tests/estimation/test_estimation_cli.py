"""``ident identify`` end to end: files in, estimate and report out, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.estimation import Estimate
from ident.ingest import write_log
from ident.robot import planar3

runner = CliRunner()


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    from tests.estimation.conftest import make_log

    folder = tmp_path_factory.mktemp("logs")
    robot = planar3()
    train = make_log(robot, duration=12.0, wrench_noise=[0.5, 0.5, 0.02])
    val = make_log(robot, duration=6.0, seed=4, wrench_noise=[0.5, 0.5, 0.02])
    write_log(train, folder / "train.csv")
    write_log(val, folder / "val.csv")
    still = make_log(robot, duration=3.0, amp=0.0)
    write_log(still, folder / "still.csv")
    return folder


def test_identify_writes_estimate_and_report(logs, tmp_path):
    out = tmp_path / "est.json"
    rep = tmp_path / "report"
    result = runner.invoke(app, [
        "identify", str(logs / "train.csv"), "--robot", "planar3", "--method", "wls",
        "--validate", str(logs / "val.csv"), "--out", str(out), "--report", str(rep),
        "--true-params", "nominal",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    est = Estimate.from_json(out)
    assert est.method == "wls" and est.values.size == 6
    assert np.all(np.abs(est.values - est.true_values) < 5 * est.std)
    assert "validation" in est.diagnostics
    for name in ("estimates.png", "validation.png", "residuals.png", "summary.txt"):
        assert (rep / name).stat().st_size > 0
    assert "Izz2 + 1*m3" in result.output


@pytest.mark.parametrize("method", ["rls", "gradient", "constrained"])
def test_other_methods_run(logs, tmp_path, method):
    out = tmp_path / "e.json"
    args = ["identify", str(logs / "train.csv"), "--robot", "planar3", "--method", method,
            "--out", str(out), "--report", str(tmp_path / "r"), "--quiet"]  # fmt: skip
    if method == "constrained":
        args += ["--physical", "--prior", "urdf", "--filter", "accel"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    est = Estimate.from_json(out)
    assert est.method == method
    if method == "constrained":
        assert est.standard is not None
    else:
        assert (tmp_path / "r" / "recursive.png").exists()


def test_known_values_from_arguments_and_files(logs, tmp_path):
    known = tmp_path / "known.json"
    known.write_text(json.dumps({"m3": 1.0}))
    out = tmp_path / "e.json"
    result = runner.invoke(app, [
        "identify", str(logs / "train.csv"), "--robot", "planar3", "--known", str(known),
        "--known", "beta1=0.333", "--out", str(out), "--quiet",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    est = Estimate.from_json(out)
    assert est.known["m3"] == 1.0 and est.values[0] == 0.333


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["still.csv", "--robot", "planar3", "--filter", "accel"], "beta1 (Izz3)"),
        (["train.csv", "--robot", "panda"], "joint"),
        (["train.csv", "--robot", "planar3", "--method", "magic"], "method"),
        (["train.csv", "--robot", "planar3", "--known", "Qxx1=2"], "Qxx1"),
        (["missing.csv", "--robot", "planar3"], "missing.csv"),
    ],
)
def test_bad_input_exits_non_zero_with_the_reason(logs, tmp_path, args, message):
    args = [str(logs / args[0]), *args[1:]]
    result = runner.invoke(app, ["identify", *args, "--out", str(tmp_path / "e.json")])
    assert result.exit_code != 0
    text = " ".join(result.output.split())
    assert message in text
    assert "Traceback" not in text


def test_nan_in_the_log_is_a_clear_error(logs, tmp_path):
    text = (logs / "train.csv").read_text().splitlines()
    cells = text[5].split(",")
    cells[-1] = "nan"
    text[5] = ",".join(cells)
    bad = tmp_path / "nan.csv"
    bad.write_text("\n".join(text) + "\n")
    result = runner.invoke(app, ["identify", str(bad), "--robot", "planar3", "--out",
                                 str(tmp_path / "e.json")])  # fmt: skip
    assert result.exit_code != 0
    assert "nan" in result.output.lower() or "finite" in result.output.lower()
