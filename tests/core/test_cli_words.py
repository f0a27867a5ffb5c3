"""The CLI's words (issue 19, item 8): choices are usage errors naming the likely word, a
misspelt robot names the likely one, ``--out -`` writes the estimate JSON on stdout, xacro files
name the command that expands them, urdfdom's own lines join the one ``error:`` line, and the
wrench columns are found under the moments' names (``Mz`` for ``tz``) as under any case.

Each call is its own process (forked from one interpreter that imported the CLI,
tests/cli_runs.py): what Pinocchio's C++ parser prints on file descriptor 2 is seen.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ident.robot import datasets_dir
from tests.cli_runs import one_error_line, run_cli_many

LOGS = datasets_dir() / "logs"
MCAP = LOGS / "planar3_excitation.mcap"
ROBOTS = datasets_dir() / "robots"
NO_LIMITS = """<robot name="r">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/>
    <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/></joint>
</robot>
"""
MACROS = """<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="length" value="0.5"/>
  <link name="base"/>
</robot>
"""


def identify(*more: str, robot: str = "planar3") -> list[str]:
    return ["identify", str(MCAP), "--robot", robot, *more]


def without_times(estimate: dict) -> dict:
    """An estimate JSON without its wall times (two runs differ only there)."""
    estimate["diagnostics"].pop("wall_time_s", None)
    estimate["data"].pop("wall_time_s", None)
    return estimate


def plain(text: str) -> str:
    """Click's usage box as one line of words."""
    return " ".join(text.translate({ord(c): " " for c in "│╭╮╰╯─"}).split())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli-words")
    (d / "arm.urdf.xacro").write_text(MACROS)
    (d / "macros.urdf").write_text(MACROS)
    (d / "no_limits.urdf").write_text(NO_LIMITS)
    text = (LOGS / "planar3_excitation.csv").read_text()
    header, _, body = text.partition("\n")
    assert header.endswith(",fx,fy,tz")
    (d / "moments.csv").write_text(header.removesuffix("fx,fy,tz") + "Fx,FY,Mz\n" + body)
    cases = {
        "method": identify("--method", "wlss", "--out", str(d / "x.json")),
        "model": identify("--model", "wrenh", "--out", str(d / "x.json")),
        "resample": identify("--resample", "medain", "--out", str(d / "x.json")),
        "robot": identify("--out", str(d / "x.json"), robot="pandaa"),
        "stdout": identify("--out", "-"),
        "stdout-quiet": identify("--out", "-", "--quiet"),
        "file": identify("--out", str(d / "e.json"), "--quiet"),
        "xacro": identify("--out", str(d / "x.json"), robot=str(d / "arm.urdf.xacro")),
        "xacro-missing": identify("--out", str(d / "x.json"), robot=str(d / "missing.xacro")),
        "macros": identify("--out", str(d / "x.json"), robot=str(d / "macros.urdf")),
        "urdfdom": ["baseparams", "--robot", str(d / "no_limits.urdf")],
        "moments": [
            "identify",
            str(d / "moments.csv"),
            "--robot",
            "planar3",
            "--out",
            str(d / "moments.json"),
            "--quiet",
        ],
        "named": [
            "identify",
            str(LOGS / "planar3_excitation.csv"),
            "--robot",
            "planar3",
            "--out",
            str(d / "named.json"),
            "--quiet",
        ],
    }
    return d, dict(zip(cases, run_cli_many(list(cases.values())), strict=True))


@pytest.mark.parametrize(
    ("case", "flag", "word"),
    [
        ("method", "--method", "wls"),
        ("model", "--model", "wrench"),
        ("resample", "--resample", "median"),
    ],
)
def test_a_word_not_among_the_choices_is_a_usage_error_with_the_likely_one(runs, case, flag, word):
    run = runs[1][case]
    assert run.returncode == 2, run.stderr
    message = plain(run.stderr)
    assert f"Invalid value for '{flag}'" in message and f"did you mean {word!r}?" in message


def test_a_misspelt_robot_names_the_likely_one(runs):
    line = one_error_line(runs[1]["robot"])
    assert "unknown robot 'pandaa'" in line and "did you mean 'panda'?" in line


def test_out_dash_writes_the_estimate_json_on_stdout_and_the_summary_on_stderr(runs):
    d, r = runs
    assert r["file"].returncode == r["stdout"].returncode == r["stdout-quiet"].returncode == 0
    written, shown = (d / "e.json").read_text(), r["stdout"].stdout
    assert shown.endswith("}\n") and shown.count("\n") == written.count("\n")  # the JSON only
    assert without_times(json.loads(shown)) == without_times(json.loads(written))
    assert without_times(json.loads(r["stdout-quiet"].stdout)) == without_times(json.loads(shown))
    assert json.loads(shown)["method"] == "wls"
    assert "estimate written to standard output" in r["stdout"].stderr
    assert "beta1" in r["stdout"].stderr  # the summary's table
    assert r["stdout-quiet"].stderr.strip() == ""


@pytest.mark.parametrize("case", ["xacro", "xacro-missing", "macros"])
def test_a_xacro_file_is_named_with_the_command_that_expands_it(runs, case):
    line = one_error_line(runs[1][case])
    assert "xacro file" in line and "> robot.urdf`" in line
    assert "`xacro " in line


def test_urdfdoms_own_lines_are_part_of_the_one_error_line(runs):
    run = runs[1]["urdfdom"]
    line = one_error_line(run)  # nothing else on stderr: the parser's lines were captured
    assert "does not parse" in line
    assert "Joint [j1] is of type REVOLUTE but it does not specify limits" in line
    assert "/project/" not in line and "at line" not in line  # the parser's build paths


def test_the_moments_columns_are_the_torque_axes(runs):
    """``Fx``, ``FY`` and ``Mz`` are found as ``fx``, ``fy`` and ``tz`` (the alias table of
    ident/ingest/columns.py, without regard to case): the same estimate as the log's names."""
    d, r = runs
    assert r["moments"].returncode == r["named"].returncode == 0, r["moments"].stderr
    moments = json.loads((d / "moments.json").read_text())
    named = json.loads((d / "named.json").read_text())
    assert moments["axes"] == named["axes"] == ["fx", "fy", "tz"]
    np.testing.assert_array_equal(moments["values"], named["values"])
