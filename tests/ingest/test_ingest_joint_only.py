"""Logs of joint data only (q, dq, tau; no wrench): valid logs, read and written by every format."""

from __future__ import annotations

import numpy as np
import pytest

from ident.errors import LogError
from ident.ingest import JointStream, Log, align, read_log, write_log
from ident.robot import planar3
from tests.ingest.ingest_helpers import joint_stream


def _joint_log(n: int = 50) -> Log:
    js = joint_stream(n=n)
    return Log(t=js.t, q=js.q, dq=js.dq, tau=js.tau, joint_names=js.names)


def test_a_log_without_wrench_has_no_axes_and_an_empty_wrench():
    log = _joint_log()
    assert not log.has_wrench and log.axes == () and log.wrench.shape == (50, 0)
    assert "axes=none" in repr(log)
    assert log.slice(10, 20).wrench.shape == (10, 0)
    # the robot's order without its sensor's axes: the log stays without a wrench
    ordered = log.replace(q=log.q[:, ::-1], dq=log.dq[:, ::-1], tau=log.tau[:, ::-1],
                          joint_names=log.joint_names[::-1]).for_robot(planar3())  # fmt: skip
    np.testing.assert_array_equal(ordered.q, log.q)
    assert ordered.axes == ()


def test_a_wrench_needs_its_axes_and_axes_need_a_wrench():
    log = _joint_log()
    with pytest.raises(LogError, match="axes must be"):
        log.replace(axes=("fx",))
    with pytest.raises(LogError, match=r"0\.\.6"):
        log.replace(wrench=np.zeros((50, 7)))


def test_joints_only_drops_the_wrench():
    js = joint_stream(n=20)
    log = Log(t=js.t, q=js.q, dq=js.dq, wrench=np.ones((20, 3)), joint_names=js.names,
              axes=("fx", "fy", "tz"))  # fmt: skip
    bare = log.joints_only()
    assert bare.axes == () and bare.wrench.shape == (20, 0)
    np.testing.assert_array_equal(bare.q, log.q)


def test_align_without_a_wrench_keeps_the_joint_samples_and_their_gaps():
    js = joint_stream(n=100)
    t = js.t.copy()
    t[60:] += 0.5
    gapped = JointStream(t, js.q, js.dq, None, js.tau, js.names, "test")
    log = align(gapped, None)
    np.testing.assert_array_equal(log.t, t)
    assert log.segments == ((0, 60), (60, 100)) and not log.has_wrench
    assert log.metadata["alignment"]["wrench"] == "none"
    grid = align(gapped, None, mode="uniform", rate=2000.0)
    assert not grid.has_wrench and len(grid.segments) == 2
    np.testing.assert_allclose(np.diff(grid.t[: grid.segments[0][1]]), 5e-4)


@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_joint_only_logs_round_trip_through_csv_and_mcap(tmp_path, suffix):
    log = _joint_log()
    path = tmp_path / f"joints{suffix}"
    write_log(log, path)
    back = read_log(path)
    assert not back.has_wrench
    assert back.equals(log, atol_t=1e-9)
    assert back.for_robot(planar3()).axes == ()
