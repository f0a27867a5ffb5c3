"""The real Panda log through the command line: ``ident identify`` then ``ident predict``.

The original CSV of ``shared/realdata/panda-gaz2019`` (upstream column names, irregular stamps,
stale rows, no accelerations) is cut by lines into its first 70 % (training) and last 30 %
(held out), both kept as written, in the test's temporary folder. ``ident identify`` reads the
training part through ``--columns`` with ``--resample median``; ``ident predict`` writes the
held-out prediction at the log's stamps; ``shared/realdata/tools/score_torque.py`` scores it,
as the library test and the published anchor.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from ident.cli import app
from tests.conftest import shared_dir
from tests.identification.test_realdata_panda import ANCHOR, FRICTION, JOINTS

COLUMNS = "q={joint}_pos,dq={joint}_vel,tau={joint}_effort"
FIT = ["--model", "torque", "--zero-phase", "--filter", "butter:4:5", "--trim", "0.1",
       "--friction", FRICTION, "--resample", "median", "--max-gap", "0.01",
       "--method", "ols"]  # fmt: skip
"""The recipe of docs/realdata.md. ``--max-gap 0.01``: the log's longest steps (8.5-8.8 ms,
dropped ticks of the robot's 1 kHz clock) are interpolated over instead of splitting it."""


def _split_lines(source, folder):
    """The first ``int(0.7 N)`` sample lines and the rest, each with the header, as written."""
    lines = source.read_text().splitlines(keepends=True)
    header, samples = lines[0], lines[1:]
    cut = int(0.7 * len(samples))
    train, valid = folder / "train.csv", folder / "valid.csv"
    train.write_text(header + "".join(samples[:cut]))
    valid.write_text(header + "".join(samples[cut:]))
    return train, valid


def _scorer_log(valid, out):
    """The held-out part in the scorer's names (``t, q_<joint>, dq_<joint>, tau_<joint>``)."""
    names = {"t": "t"}
    for j in JOINTS:
        names |= {f"{j}_pos": f"q_{j}", f"{j}_vel": f"dq_{j}", f"{j}_effort": f"tau_{j}"}
    pd.read_csv(valid).rename(columns=names)[list(names.values())].to_csv(out, index=False)
    return out


def _run(args):
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return result.output


@pytest.mark.slow
@pytest.mark.parametrize("armature", [False, True], ids=["no-armature", "armature"])
def test_cli_on_the_original_panda_csv_beats_the_least_squares_anchor(tmp_path, armature):
    folder = shared_dir("realdata", "panda-gaz2019")
    train, valid = _split_lines(folder / "panda_exciting_traj1_DERIVED.csv", tmp_path)
    urdf = str(folder / "panda_arm_gaz2019_DERIVED.urdf")
    est, pred = tmp_path / "panda.json", tmp_path / "pred.csv"
    _run(["identify", str(train), "--robot", urdf, "--columns", COLUMNS, *FIT,
          *(["--armature"] if armature else []), "--out", str(est), "--quiet"])  # fmt: skip
    estimate = json.loads(est.read_text())
    assert estimate["options"]["resample"] == "median"
    assert ("Ia3" in estimate["names"]) is armature and "fc7" in estimate["names"]
    _run(["predict", str(est), str(valid), "--robot", urdf, "--columns", COLUMNS,
          "--filter", "butter:4:10", "--out", str(pred)])  # fmt: skip
    written = pd.read_csv(pred)
    stamps = pd.read_csv(valid)["t"].to_numpy()
    np.testing.assert_array_equal(written["t"].to_numpy(), stamps)  # at the log's own stamps
    scorer = shared_dir("realdata", "tools", "score_torque.py")
    measured = _scorer_log(valid, tmp_path / "measured.csv")
    proc = subprocess.run([sys.executable, str(scorer), str(measured), str(pred)],
                          capture_output=True, text=True, check=True)  # fmt: skip
    nrmse = np.array(json.loads(proc.stdout)["nrmse_percent"])
    print(f"ident CLI held-out NRMSE % (armature={armature}):", nrmse)
    assert np.all(nrmse <= ANCHOR), (nrmse, ANCHOR)


def test_the_original_panda_csv_without_resampling_says_how_to_resample(tmp_path):
    folder = shared_dir("realdata", "panda-gaz2019")
    urdf = str(folder / "panda_arm_gaz2019_DERIVED.urdf")
    result = CliRunner().invoke(app, [
        "identify", str(folder / "panda_exciting_traj1_DERIVED.csv"), "--robot", urdf,
        "--columns", COLUMNS, "--model", "torque", "--out", str(tmp_path / "e.json"), "--quiet",
    ])  # fmt: skip
    assert result.exit_code == 1
    assert result.output.startswith("error: filtering needs uniformly spaced samples")
    assert "--resample median" in result.output
