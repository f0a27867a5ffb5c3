"""`ident robots` and `ident baseparams` through the CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from typer.testing import CliRunner

from ident.cli import app
from tests.cli_runs import run_cli_many

runner = CliRunner()


def test_baseparams_planar3_prints_the_papers_beta():
    result = runner.invoke(app, ["baseparams", "--robot", "planar3", "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["n_base"] == 6
    assert [round(p["value"], 3) for p in payload["parameters"]] == [
        0.333,
        0.5,
        1.333,
        1.5,
        2.333,
        2.5,
    ]
    assert payload["parameters"][4]["name"] == "Izz1 + 1*m2 + 1*m3"
    assert payload["relation"]["deducible"] is True
    table = runner.invoke(app, ["baseparams", "--robot", "planar3"])
    assert table.exit_code == 0
    assert "Izz2 + 1*m3" in table.output and "2.333" in table.output


def test_baseparams_torque_model_and_known_override():
    result = runner.invoke(app, ["baseparams", "--robot", "planar3", "--model", "torque", "--json"])
    assert json.loads(result.output)["n_base"] == 5
    result = runner.invoke(app, ["baseparams", "--robot", "planar3", "--known", "none", "--json"])
    assert json.loads(result.output)["n_base"] == 9


def test_robots_lists_builtins_and_urdfs():
    result = runner.invoke(app, ["robots", "--json"])
    assert result.exit_code == 0
    names = {row["name"]: row for row in json.loads(result.output)}
    assert names["planar3"]["joints"] == 3
    assert names["panda"]["joints"] == 7
    assert names["rpr"]["kinds"] == "RPR"


def test_bad_input_is_a_message_and_exit_1_not_a_traceback(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot>")
    cases = [
        ["baseparams", "--robot", "nosuch"],
        ["baseparams", "--robot", "planar3", "--known", "mass=1"],
        ["baseparams", "--robot", "planar3", "--model", "energy"],
        ["baseparams", "--robot", str(broken)],
    ]
    for args, proc in zip(cases, run_cli_many(cases), strict=True):  # forked processes
        assert proc.returncode == 1, (args, proc.stderr)
        assert "error:" in proc.stderr
        assert "Traceback" not in proc.stderr


def test_an_error_is_one_line_however_long(tmp_path):
    deep = tmp_path.joinpath(*(["a-rather-long-directory-name"] * 8), "robot.urdf")
    proc = subprocess.run(
        [sys.executable, "-m", "ident.cli", "baseparams", "--robot", str(deep)],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, "COLUMNS": "60"},
    )
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), proc.stderr
