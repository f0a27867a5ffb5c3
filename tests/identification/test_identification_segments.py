"""Irregular stamps and gaps: ``resample`` and ``max_gap`` of the rows (issue 10, item 6)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.dynamics import base_wrench_value, inverse_dynamics
from ident.errors import InputError, LogError
from ident.identification import RowSpec, identify
from ident.identification.segments import Segment, fresh_rows, log_segments, segment_bounds
from ident.ingest import Log
from ident.ingest.csv import write_csv
from ident.regressors import sensor_wrench
from ident.robot import load_robot


def _log_at(robot, synth, t, *, seed=0):
    """A noise-free log of ``robot`` sampled exactly at the stamps ``t`` (no accelerations)."""
    q, dq, ddq = synth.excitation(robot.n_joints, t, seed=seed)
    pi = robot.nominal
    wrench = sensor_wrench(robot, base_wrench_value(robot, pi, q, dq, ddq))
    tau = inverse_dynamics(robot, pi, q, dq, ddq)
    return Log(t=t, q=q, dq=dq, tau=tau, wrench=wrench, joint_names=robot.joint_names,
               axes=robot.sensor.axes)  # fmt: skip


def _rel_errors(est):
    true = est.true_values
    floor = 1e-2 * np.abs(true).max()
    return np.abs(est.values - true) / np.maximum(np.abs(true), floor)


@pytest.mark.parametrize("model", ["wrench", "torque"])
@pytest.mark.parametrize("form", ["filtered", "zero-phase"])
def test_a_gap_splits_the_log_like_two_logs_identified_together(synth, model, form):
    robot = load_robot("planar3")
    t = np.arange(0.0, 16.0, 1e-3)
    log = _log_at(robot, synth, t)
    first, second = log.slice(0, 7000), log.slice(7600, log.n_samples)  # a 0.6 s gap between
    keep = np.r_[0:7000, 7600 : log.n_samples]
    gapped = Log(t=log.t[keep], q=log.q[keep], dq=log.dq[keep], tau=log.tau[keep],
                 wrench=log.wrench[keep], joint_names=log.joint_names, axes=log.axes)  # fmt: skip
    assert gapped.segments == ((0, gapped.n_samples),)  # one segment as made in memory
    spec = RowSpec(form=form, model=model)
    both = identify([first, second], robot, method="ols", spec=spec, true_params=robot.nominal)
    for max_gap in (None, 0.1):  # the default (5 median steps) and a stated limit
        one = identify([gapped], robot, method="ols", spec=RowSpec(form=form, model=model,
                       max_gap=max_gap), true_params=robot.nominal)  # fmt: skip
        np.testing.assert_allclose(one.values, both.values, rtol=1e-10, atol=0)
        assert one.data["n_samples_used"] == both.data["n_samples_used"]
    assert _rel_errors(both).max() <= 1e-6
    # a limit above the gap keeps one segment: its steps are then not uniform
    with pytest.raises(LogError, match="--resample median"):
        identify([gapped], robot, method="ols", spec=RowSpec(form=form, model=model, max_gap=1.0))


def test_max_gap_joins_the_segments_of_a_reader_split_at_shorter_steps(synth):
    robot = load_robot("planar3")
    log = _log_at(robot, synth, np.arange(0.0, 2.0, 1e-3))
    split = log.replace(segments=((0, 800), (800, log.n_samples)))  # as a reader's split
    assert segment_bounds(split, RowSpec()) == [(0, 800), (800, log.n_samples)]
    assert segment_bounds(split, RowSpec(max_gap=0.002)) == [(0, log.n_samples)]
    assert segment_bounds(split, RowSpec(max_gap=0.0005)) == [(i, i + 1) for i in range(2000)]


@pytest.mark.parametrize("form", ["filtered", "zero-phase"])
def test_resampling_a_uniformly_sampled_log_is_the_identity(synth, form):
    robot = load_robot("planar3")
    log = synth.make_log(robot, duration=6.0).replace(ddq=None)
    plain = identify([log], robot, method="ols", spec=RowSpec(form=form))
    resampled = identify([log], robot, method="ols", spec=RowSpec(form=form, resample="median"))
    np.testing.assert_array_equal(resampled.values, plain.values)
    (seg,) = log_segments(log, RowSpec(resample="median"))
    assert seg.t is not None and np.shares_memory(seg.t, log.t)  # kept as it is, not copied


def _irregular_stamps(n, dt, rng):
    """Stamps of a 1 kHz clock read late by 0..0.6 ms, with dropped ticks (steps of 2-3 dt)."""
    ticks = np.cumsum(rng.choice([1, 1, 1, 1, 1, 1, 1, 1, 2, 3], size=n))
    return ticks * dt + rng.uniform(0.0, 0.6e-3, n)


@pytest.mark.parametrize("model", ["wrench", "torque"])
def test_an_irregular_log_with_stale_rows_is_identified_after_resampling(synth, model):
    robot = load_robot("planar3")
    rng = np.random.default_rng(7)
    t = np.sort(_irregular_stamps(15000, 1e-3, rng))
    log = _log_at(robot, synth, t)
    stale = np.flatnonzero(rng.random(log.n_samples) < 0.05)
    stale = stale[(stale > 0) & (stale < log.n_samples - 1)]
    arrays = {name: np.array(getattr(log, name)) for name in ("q", "dq", "tau", "wrench")}
    for k in stale:  # the logger read the previous sample again, stamped late
        for x in arrays.values():
            x[k] = x[k - 1]
    log = log.replace(**arrays)
    with pytest.raises(LogError, match="--resample median"):
        identify([log], robot, method="ols", spec=RowSpec(model=model, form="zero-phase"))
    spec = RowSpec(model=model, form="zero-phase", resample="median", max_gap=0.01)
    est = identify([log], robot, method="ols", spec=spec, true_params=robot.nominal)
    err = _rel_errors(est)
    # linear interpolation over steps of 1-3 ms: measured max 3.5e-5 (wrench), 2.2e-6
    # (torque); on the uniform stamps 4e-10
    assert err.max() <= {"wrench": 3e-4, "torque": 3e-5}[model], (
        model,
        err.max(),
        est.names[int(np.argmax(err))],
    )
    assert est.options["resample"] == "median" and est.options["max_gap_s"] == 0.01


def test_stale_rows_are_dropped_but_the_last_row_is_kept():
    t = np.array([0.0, 1.0, 2.1, 2.9, 4.0, 5.2])
    q = np.array([[0.0], [1.0], [1.0], [2.0], [3.0], [3.0]])
    seg = Segment(t, q, q * 0 + 1.0, np.zeros((6, 0)), None, None)
    np.testing.assert_array_equal(fresh_rows(seg), [True, True, False, True, True, True])


@pytest.mark.parametrize(
    ("words", "match"),
    [({"resample": "cubic"}, "resample must be one of"), ({"max_gap": -1.0}, "max_gap must be")],
)
def test_bad_resample_and_max_gap_are_input_errors(words, match):
    with pytest.raises(InputError, match=match):
        RowSpec.parse(**words)


def test_cli_resample_and_max_gap(synth, tmp_path):
    robot = load_robot("planar3")
    rng = np.random.default_rng(1)
    log = _log_at(robot, synth, np.sort(_irregular_stamps(6000, 1e-3, rng)))
    path = tmp_path / "irregular.csv"
    write_csv(log, path)
    base = ["identify", str(path), "--robot", "planar3", "--method", "ols", "--quiet"]
    out = tmp_path / "est.json"
    bad = CliRunner().invoke(app, [*base, "--resample", "none", "--out", str(out)])
    assert bad.exit_code == 1 and "--resample median" in bad.output
    assert bad.output.strip().startswith("error:") and len(bad.output.strip().splitlines()) == 1
    good = CliRunner().invoke(app, [*base, "--resample", "median", "--max-gap", "0.01",
                                    "--out", str(out)])  # fmt: skip
    assert good.exit_code == 0, good.output
    auto = CliRunner().invoke(app, [*base, "--out", str(out)])  # the default: resampled
    assert auto.exit_code == 0, auto.output
    assert json.loads(out.read_text())["data"]["n_resampled_segments"] >= 1
    wrong = CliRunner().invoke(app, [*base, "--resample", "cubic", "--out", str(out)])
    assert wrong.exit_code != 0 and "'cubic' is not one of auto, none, median" in wrong.output


@pytest.mark.parametrize("max_gap", [None, 0.1])
def test_a_stream_splits_at_a_gap_like_the_batch(synth, max_gap):
    from ident.identification import StreamIdentifier

    robot = load_robot("planar3")
    log = _log_at(robot, synth, np.arange(0.0, 12.0, 1e-3))
    keep = np.r_[0:5000, 5600 : log.n_samples]
    gapped = Log(t=log.t[keep], q=log.q[keep], dq=log.dq[keep], tau=log.tau[keep],
                 wrench=log.wrench[keep], joint_names=log.joint_names, axes=log.axes)  # fmt: skip
    words = {"model": "combined", "max_gap": max_gap, "friction": "none", "armature": False}
    batch = identify([gapped], robot, method="ols", spec=RowSpec.parse(**words))
    stream = StreamIdentifier(robot, method="ols", **words)
    for lo in range(0, gapped.n_samples, 700):  # the gap falls inside a chunk
        sl = slice(lo, lo + 700)
        stream.feed(gapped.t[sl], gapped.q[sl], gapped.dq[sl], gapped.wrench[sl],
                    tau=gapped.tau[sl])  # fmt: skip
    report = stream.report()
    np.testing.assert_allclose(report.values, batch.values, rtol=1e-10, atol=1e-13)
    assert stream.fitting.n_rows == batch.data["n_samples_used"]


def test_a_stream_refuses_resampling():
    from ident.identification import StreamIdentifier

    with pytest.raises(InputError, match="needs the whole log"):
        StreamIdentifier(load_robot("planar3"), model="torque", resample="median")
