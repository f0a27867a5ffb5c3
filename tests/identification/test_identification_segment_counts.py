"""What became of the samples, told truthfully, and options that leave nothing (issue 19).

Items 5 and 6: the estimate's data counts the samples read, resampled, trimmed and used (they
add up); segmentation is linear in the log (a ``max_gap`` below the step costs one pass over
the stamps, no segment is built), and an option that leaves no usable row is an error naming
it (``--max-gap (max_gap)``, ``--trim (trim)``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.dynamics import base_wrench_value, inverse_dynamics
from ident.errors import NotExcitedError
from ident.identification import RowSpec, identify, segments
from ident.identification import rows as rows_module
from ident.identification.segments import SegmentCounts, log_segments, segment_bounds
from ident.ingest import Log
from ident.ingest.csv import write_csv
from ident.regressors import sensor_wrench
from ident.report.summary import samples_text, summary_text
from ident.robot import load_robot


def _log_at(robot, synth, t, *, seed=0):
    """A noise-free log of ``robot`` sampled exactly at the stamps ``t`` (no accelerations)."""
    q, dq, ddq = synth.excitation(robot.n_joints, t, seed=seed)
    pi = robot.nominal
    wrench = sensor_wrench(robot, base_wrench_value(robot, pi, q, dq, ddq))
    tau = inverse_dynamics(robot, pi, q, dq, ddq)
    return Log(t=t, q=q, dq=dq, tau=tau, wrench=wrench, joint_names=robot.joint_names,
               axes=robot.sensor.axes)  # fmt: skip


def _plain_log(t, robot):
    """A cheap log at the stamps ``t`` (sines: nothing to identify, only to segment)."""
    n = robot.n_joints
    w = np.arange(1, n + 1, dtype=float)
    return Log(t=t, q=np.sin(np.outer(t, w)), dq=np.cos(np.outer(t, w)),
               tau=np.zeros((t.size, n)), wrench=np.zeros((t.size, len(robot.sensor.axes))),
               joint_names=robot.joint_names, axes=robot.sensor.axes)  # fmt: skip


@pytest.fixture
def calls(monkeypatch):
    """How often the per-segment work runs: stamps checked, segments resampled, rows made."""
    count = {"is_uniform": 0, "resample_segment": 0, "segment_dt": 0, "RowStream": 0}

    def counting(module, name):
        original = getattr(module, name)

        def wrapper(*args, **kwargs):
            count[name] += 1
            return original(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapper)

    for name in ("is_uniform", "resample_segment", "segment_dt"):
        counting(segments, name)
    counting(rows_module, "RowStream")
    return count


@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_a_max_gap_below_the_step_of_a_long_log_is_an_error_naming_it(calls, jitter):
    robot = load_robot("planar3")
    rng = np.random.default_rng(3)
    n, dt = 100_000, 1e-3
    t = np.cumsum(dt * (1.0 + jitter * rng.uniform(-1.0, 1.0, n)))
    log = _plain_log(t, robot)
    spec = RowSpec.parse(max_gap=0.95 * dt * (1.0 - jitter))  # every step (nearly) splits
    with pytest.raises(NotExcitedError, match=r"--max-gap \(max_gap\)") as info:
        identify([log], robot, method="ols", spec=spec)
    assert "median step" in str(info.value)
    # no segment got as far as its stamps being checked, resampled or its rows made
    assert calls == {"is_uniform": 0, "resample_segment": 0, "segment_dt": 0, "RowStream": 0}
    counts = SegmentCounts()
    assert list(log_segments(log, spec, counts)) == []
    assert counts.n_short_samples == counts.n_read == n
    assert counts.n_segments == counts.n_short_segments > n // 2


def test_segmentation_builds_each_usable_segment_once(calls):
    robot = load_robot("planar3")
    t = np.arange(0.0, 20.0, 1e-3)
    t[10_000:] += 0.5  # one gap of 0.5 s: two segments of 10 s
    log = _plain_log(t, robot)
    assert len(list(log_segments(log, RowSpec.parse()))) == 2
    assert calls["segment_dt"] == 2 and calls["resample_segment"] == 0


def test_a_max_gap_that_cuts_the_log_into_short_pieces_is_named(synth):
    robot = load_robot("planar3")
    t = np.arange(0.0, 6.0, 1e-3)
    t += 0.002 * (np.arange(t.size) // 500)  # a 3 ms step every 0.5 s
    log = _log_at(robot, synth, t)
    spec = RowSpec.parse(max_gap=0.002)  # cuts at the 3 ms steps: 0.5 s pieces, trim 1.7 s
    with pytest.raises(NotExcitedError, match=r"--max-gap \(max_gap\) 0.002 s") as info:
        identify([log], robot, method="ols", spec=spec)
    assert "12 segments" in str(info.value)
    identify([log], robot, method="ols", spec=RowSpec.parse())  # the default joins them


def test_a_trim_longer_than_every_segment_is_named(synth):
    robot = load_robot("planar3")
    log = _log_at(robot, synth, np.arange(0.0, 2.0, 1e-3))
    with pytest.raises(NotExcitedError, match=r"--trim \(trim\) 5 s is longer than every"):
        identify([log], robot, method="ols", spec=RowSpec.parse(trim=5.0))
    short = log.slice(0, 1000)  # 1 s: shorter than the default trim of butter:4:5 (1.72 s)
    with pytest.raises(NotExcitedError, match=r"the default trim \(--trim, trim") as info:
        identify([short], robot, method="ols", spec=RowSpec.parse())
    assert "1.72 s" in str(info.value) and "the longest 0.999 s" in str(info.value)


def test_the_cli_names_max_gap_and_trim(synth, tmp_path):
    robot = load_robot("planar3")
    path = tmp_path / "log.csv"
    write_csv(_log_at(robot, synth, np.arange(0.0, 3.0, 1e-3)), path)
    base = ["identify", str(path), "--robot", "planar3", "--out", str(tmp_path / "e.json")]
    gap = CliRunner().invoke(app, [*base, "--max-gap", "0.0005"])
    assert gap.exit_code == 1 and "--max-gap (max_gap) 0.0005 s" in gap.output, gap.output
    trim = CliRunner().invoke(app, [*base, "--trim", "4"])
    assert trim.exit_code == 1 and "--trim (trim) 4 s" in trim.output, trim.output


def _stale_irregular(robot, synth, n, rng):
    """An irregular log (late reads, dropped ticks up to 9 ms) with 5 % stale rows."""
    ticks = np.cumsum(rng.choice([1] * 30 + [2, 3, 9], size=n))
    t = np.sort(ticks * 1e-3 + rng.uniform(0.0, 0.6e-3, n))
    log = _log_at(robot, synth, t)
    stale = np.flatnonzero(rng.random(n) < 0.05)
    stale = stale[(stale > 0) & (stale < n - 1) & (np.diff(stale, prepend=-2) > 1)]
    arrays = {name: np.array(getattr(log, name)) for name in ("q", "dq", "tau", "wrench")}
    for k in stale:
        for x in arrays.values():
            x[k] = x[k - 1]
    return log.replace(**arrays), stale.size


@pytest.mark.parametrize("model", ["wrench", "torque"])
def test_the_counts_of_a_resampled_log_add_up(synth, model):
    robot = load_robot("planar3")
    log, n_stale = _stale_irregular(robot, synth, 8000, np.random.default_rng(5))
    log = log.replace(segments=((0, 4000), (4000, log.n_samples)))  # as a reader's split
    spec = RowSpec.parse(model=model)  # resample auto: irregular stamps resampled
    assert spec.resample == "auto" and spec.gap_limit(log.dt) == pytest.approx(0.02)
    assert segment_bounds(log, spec) == [(0, log.n_samples)]  # 9 ms drops interpolated over
    est = identify([log], robot, method="ols", spec=spec)
    d = est.data
    assert d["n_read"] == d["n_samples"] == log.n_samples
    assert (d["n_segments"], d["n_resampled_segments"], d["n_short_segments"]) == (1, 1, 0)
    assert d["n_stale"] == n_stale and d["n_resampled_read"] == log.n_samples
    grid = int(np.floor((log.t[-1] - log.t[0]) / log.dt * (1 + 1e-12))) + 1
    assert d["n_resampled"] == grid > d["n_read"]  # more samples on the grid than read ...
    trim = spec.trim_samples(log.dt)
    assert d["n_trimmed"] == trim and d["trim_s"] == pytest.approx(trim * log.dt)
    assert d["n_samples_used"] == grid - trim  # ... and the rows are what is left of them
    assert est.options["resample"] == "auto"
    text = summary_text(est)
    assert f"{d['n_read']} samples read, {d['n_samples_used']} used" in text
    assert " of " not in text.splitlines()[1].split(";")[0]  # no "used of read"
    line = samples_text(d)
    assert f"{n_stale} stale rows dropped first, became {grid}" in line
    assert f"{trim} trimmed at the segment starts" in line and line.endswith(f"{grid - trim} used")


def test_the_counts_of_short_segments_and_the_gravity_model(synth):
    robot = load_robot("planar3")
    t = np.arange(0.0, 8.0, 1e-3)
    t[7000:] += 1.0  # the last second after a gap: shorter than the trim
    log = _log_at(robot, synth, t)
    est = identify([log], robot, method="ols", spec=RowSpec.parse())
    d = est.data
    assert (d["n_segments"], d["n_short_segments"], d["n_short_samples"]) == (2, 1, 1000)
    assert d["n_samples_used"] == 7000 - d["n_trimmed"] and d["n_resampled_segments"] == 0
    assert "1000 in 1 segment(s) too short for a row after the trim: dropped" in samples_text(d)


def test_the_cli_summary_says_what_the_resampling_and_the_trim_did(synth, tmp_path):
    robot = load_robot("planar3")
    log, _ = _stale_irregular(robot, synth, 6000, np.random.default_rng(2))
    path = tmp_path / "irregular.csv"
    write_csv(log, path)
    out = tmp_path / "e.json"
    result = CliRunner().invoke(app, ["identify", str(path), "--robot", "planar3", "--method",
                                      "ols", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())["data"]
    assert f"samples: {samples_text(data)}" in result.output
    assert "resampled onto a uniform" in result.output and "trimmed at the segment" in result.output
    assert data["n_read"] == log.n_samples == data["n_samples"]
