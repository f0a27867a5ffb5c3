"""Joints and wrench in separate files (issue 19, item 4): ``ident identify JOINTS --wrench
WRENCH`` (several pairs) gives the estimate of the merged file, every digit.

The pair is read as ``read_log((joints, wrench))`` reads it (the wrench interpolated linearly
onto the joint stamps); the merged file is that log written as one wide CSV (17 significant
digits: it reads back to the same floats), so the rows, and the estimates, are the same bit
for bit. The bundled ``planar3_excitation.csv`` is the same run (the same Fourier excitation,
datasets/README.md) sampled otherwise (500 Hz for both streams instead of 1 kHz joints and a
400 Hz wrench): its estimate agrees to what the sampling and the interpolation allow.
"""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from ident.baseparams import base_parameters
from ident.cli import app
from ident.ingest import read_log, write_log
from ident.robot import datasets_dir, planar3
from tests.service.logdata import exciting_log

runner = CliRunner()
LOGS = datasets_dir() / "logs"
PAIR = (str(LOGS / "planar3_joints.csv"), str(LOGS / "planar3_wrench.csv"))


def _identify(*args: str, out) -> dict:
    result = runner.invoke(app, ["identify", *args, "--robot", "planar3", "--out", str(out),
                                 "--quiet"])  # fmt: skip
    assert result.exit_code == 0, result.output
    return json.loads(out.read_text())


def test_a_pair_gives_the_estimate_of_the_merged_file(tmp_path):
    merged = tmp_path / "merged.csv"
    write_log(read_log(PAIR), merged)
    pair = _identify(PAIR[0], "--wrench", PAIR[1], out=tmp_path / "pair.json")
    one = _identify(str(merged), out=tmp_path / "merged.json")
    for key in ("values", "std", "covariance", "names", "expressions", "diagnostics"):
        if key == "diagnostics":
            pair[key].pop("wall_time_s"), one[key].pop("wall_time_s")
        assert pair[key] == one[key], key  # the same floats: exact
    assert pair["data"]["logs"] == [f"{PAIR[0]}+{PAIR[1]}"]
    assert pair["data"]["n_samples"] == one["data"]["n_samples"] == 6001
    # the bundled wide CSV of the same run, sampled otherwise: both at the true parameters to
    # what their sampling allows (measured, of the largest: 2.5e-5 for the pair, whose 400 Hz
    # wrench is interpolated linearly onto the 1 kHz joint stamps; 7e-10 for the wide CSV)
    bundled = _identify(str(LOGS / "planar3_excitation.csv"), out=tmp_path / "bundled.json")
    robot = planar3()
    truth = base_parameters(robot).values(robot.nominal)
    scale = np.abs(truth).max()
    assert np.abs(np.array(pair["values"]) - truth).max() <= 1e-4 * scale
    assert np.abs(np.array(bundled["values"]) - truth).max() <= 1e-8 * scale


def test_several_pairs_and_the_refusals(tmp_path):
    second = exciting_log(planar3(), duration=3.0, seed=1)
    pairs = [PAIR, (str(tmp_path / "j2.csv"), str(tmp_path / "w2.csv"))]
    write_log(second, pairs[1])  # a CSV pair: joints and wrench files
    merged = [tmp_path / "m1.csv", tmp_path / "m2.csv"]
    for pair, path in zip(pairs, merged, strict=True):
        write_log(read_log(pair), path)
    two = _identify(pairs[0][0], pairs[1][0], "--wrench", pairs[0][1], "--wrench", pairs[1][1],
                    out=tmp_path / "two.json")  # fmt: skip
    one = _identify(*map(str, merged), out=tmp_path / "one.json")
    assert two["values"] == one["values"] and two["std"] == one["std"]
    assert two["data"]["n_logs"] == 2
    result = runner.invoke(app, ["identify", *PAIR, "--wrench", PAIR[1], "--robot", "planar3",
                                 "--out", str(tmp_path / "x.json")])  # fmt: skip
    assert result.exit_code == 1 and "--wrench is given 1 times for 2 logs" in result.output
