"""The real Panda log through the command line: ``ident identify`` then ``ident predict``.

The original CSV of ``shared/realdata/panda-gaz2019`` (upstream column names, irregular stamps,
stale rows, no accelerations) is cut by lines into its first 70 % (training) and last 30 %
(held out), both kept as written, in the test's temporary folder. ``ident identify`` reads the
training part through ``--columns``; ``ident predict`` writes the held-out prediction at the
log's stamps; ``shared/realdata/tools/score_torque.py`` scores it, as the library test and the
published anchor (:mod:`tests.identification.realdata_defaults` prints the table of
docs/realdata.md the same way).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.identification.words import DEFAULT_FRICTION
from tests.conftest import shared_dir
from tests.identification.realdata_defaults import (
    ANCHOR,
    COLUMNS,
    TUNED,
    TUNED_NRMSE,
    Held,
)

FIT = [word for word in TUNED if word != "--armature"]
"""The recipe the docs gave until issue 19, with the armature as the test's parameter.
``--max-gap 0.01``: the log's longest steps (8.5-8.8 ms, dropped ticks of the robot's 1 kHz
clock) are interpolated over instead of splitting it."""


@pytest.fixture
def held(tmp_path):
    return Held(shared_dir("realdata", "panda-gaz2019"), shared_dir("realdata", "tools"), tmp_path)


@pytest.mark.slow
def test_the_defaults_alone_beat_the_anchor_and_the_tuned_recipe(held):
    nrmse = held.nrmse([], [])  # ident identify ... --model torque; ident predict: nothing else
    print("ident CLI held-out NRMSE % (defaults only):", nrmse)
    assert np.all(nrmse <= ANCHOR), (nrmse, ANCHOR)
    # within 5 % of the recipe tuned on this log, joint by joint (measured: better on all but
    # J2, 1.54 vs 1.52)
    assert np.all(nrmse <= 1.05 * TUNED_NRMSE), (nrmse, TUNED_NRMSE)
    estimate = json.loads((held.work / "run.json").read_text())
    options, data = estimate["options"], estimate["data"]
    # the joint side and the corner are the cross-validation's choice, recorded with it
    record = estimate["diagnostics"]["selection"]
    chosen = record["candidates"][record["chosen"]]
    assert record["candidates"][0]["friction"] == DEFAULT_FRICTION
    assert (options["friction"], options["armature"]) == (chosen["friction"], chosen["armature"])
    assert options["filter"] == chosen["filter"] and record["judged_by"] == "butter:4:10"
    assert options["select"] == "cv" and len(record["candidates"]) == 168
    assert options["resample"] == "auto" and data["n_resampled_segments"] == 1
    assert data["n_segments"] == 1  # the 8.8 ms dropped ticks are interpolated over
    assert "Ia3" in estimate["names"] and "fc7" in estimate["names"]


@pytest.mark.slow
@pytest.mark.parametrize("armature", [False, True], ids=["no-armature", "armature"])
def test_cli_on_the_original_panda_csv_beats_the_least_squares_anchor(held, armature):
    fit = [*FIT, "--armature" if armature else "--no-armature"]
    nrmse = held.nrmse(fit, ["--filter", "butter:4:10"])
    estimate = json.loads((held.work / "run.json").read_text())
    assert estimate["options"]["resample"] == "median"
    assert ("Ia3" in estimate["names"]) is armature and "fc7" in estimate["names"]
    written = pd.read_csv(held.work / "run.csv")
    stamps = pd.read_csv(held.valid)["t"].to_numpy()
    np.testing.assert_array_equal(written["t"].to_numpy(), stamps)  # at the log's own stamps
    print(f"ident CLI held-out NRMSE % (armature={armature}):", nrmse)
    assert np.all(nrmse <= ANCHOR), (nrmse, ANCHOR)
    if armature:
        np.testing.assert_allclose(nrmse, TUNED_NRMSE, atol=0.011)  # the docs' tuned row


def test_the_original_panda_csv_without_resampling_says_how_to_resample(tmp_path):
    folder = shared_dir("realdata", "panda-gaz2019")
    urdf = str(folder / "panda_arm_gaz2019_DERIVED.urdf")
    result = CliRunner().invoke(app, [
        "identify", str(folder / "panda_exciting_traj1_DERIVED.csv"), "--robot", urdf,
        "--columns", COLUMNS, "--model", "torque", "--resample", "none",
        "--out", str(tmp_path / "e.json"), "--quiet",
    ])  # fmt: skip
    assert result.exit_code == 1
    assert result.output.startswith("error: filtering needs uniformly spaced samples")
    assert "--resample median" in result.output
    assert "--resample (resample) is 'none'" in result.output
