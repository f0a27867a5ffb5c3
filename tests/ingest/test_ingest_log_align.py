"""The Log's validation and methods, and alignment against exact analytic cases."""

from __future__ import annotations

import numpy as np
import pytest

from ident.errors import LogError, UnknownJointError
from ident.ingest import JointStream, Log, LogWarning, WrenchStream, align
from ident.robot import planar3
from tests.ingest.ingest_helpers import joint_stream, linear_wrench


def _log(n=10, k=3, **changes):
    base = dict(
        t=np.arange(n) * 0.01,
        q=np.zeros((n, 3)),
        dq=np.ones((n, 3)),
        wrench=np.zeros((n, k)),
        joint_names=("joint1", "joint2", "joint3"),
        axes=("fx", "fy", "tz") if k == 3 else (),
    )
    base.update(changes)
    return Log(**base)


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        ({"q": np.zeros((9, 3))}, r"q must have shape \(N, n\)"),
        ({"wrench": np.zeros((10, 7))}, "wrench must have shape"),
        ({"t": np.zeros(10)}, "strictly increasing"),
        ({"dq": np.full((10, 3), np.nan)}, "dq must be finite"),
        ({"axes": ("fy", "fx", "tz")}, "in that order"),
        ({"axes": ("fx", "fy")}, "3 distinct names"),
        ({"joint_names": ("a", "a", "b")}, "distinct names"),
        ({"segments": ((0, 4), (5, 10))}, "partition"),
        ({"segments": ((0, 4),)}, "cover"),
        ({"t": []}, "at least one sample"),
        ({"q": "abc"}, "must be numeric|2-D"),
        ({"tau": np.zeros((10, 2))}, "tau must have shape"),
    ],
)
def test_invalid_logs_are_refused(changes, pattern):
    with pytest.raises(LogError, match=pattern):
        _log(**changes)


def test_defaults_read_only_and_sizes():
    log = Log(t=np.arange(4.0), q=np.zeros((4, 2)), dq=np.zeros((4, 2)), wrench=np.zeros((4, 6)))
    assert log.joint_names == ("joint1", "joint2")
    assert log.axes == ("fx", "fy", "fz", "tx", "ty", "tz")
    assert log.segments == ((0, 4),)
    assert (log.n_samples, log.n_joints, log.n_axes, log.dt, log.duration) == (4, 2, 6, 1.0, 3.0)
    for array in (log.t, log.q, log.dq, log.wrench):
        assert not array.flags.writeable
    with pytest.raises(TypeError):
        log.metadata["x"] = 1  # frozen mapping
    with pytest.raises(LogError, match="3 columns"):
        Log(t=np.arange(4.0), q=np.zeros((4, 2)), dq=np.zeros((4, 2)), wrench=np.zeros((4, 3)))


def test_slice_and_segment_logs():
    log = _log(n=10, segments=((0, 3), (3, 7), (7, 10)))
    part = log.slice(2, 8)
    assert part.segments == ((0, 1), (1, 5), (5, 6))
    pieces = log.segment_logs()
    assert [p.n_samples for p in pieces] == [3, 4, 3]
    np.testing.assert_array_equal(pieces[1].t, log.t[3:7])
    with pytest.raises(LogError, match="empty"):
        log.slice(5, 5)


def test_for_robot_reorders_drops_extras_and_selects_axes():
    n = 5
    q = np.arange(n * 4, dtype=float).reshape(n, 4)
    log = Log(
        t=np.arange(n) * 0.1,
        q=q,
        dq=q + 100,
        wrench=np.arange(n * 6.0).reshape(n, 6),
        joint_names=("joint3", "gripper", "joint1", "joint2"),
    )
    with pytest.warns(LogWarning, match="gripper"):
        out = log.for_robot(planar3())
    assert out.joint_names == ("joint1", "joint2", "joint3")
    np.testing.assert_array_equal(out.q, q[:, [2, 3, 0]])
    np.testing.assert_array_equal(out.dq, q[:, [2, 3, 0]] + 100)
    assert out.axes == ("fx", "fy", "tz")
    np.testing.assert_array_equal(out.wrench, log.wrench[:, [0, 1, 5]])
    assert out.metadata["dropped_joints"] == ("gripper",)
    with pytest.raises(UnknownJointError, match="joint2"):
        log.replace(joint_names=("joint3", "gripper", "joint1", "x")).for_robot(planar3())
    with pytest.raises(LogError, match="missing"):
        _log(k=3, wrench=np.zeros((10, 2)), axes=("fx", "fy")).for_robot(planar3())


def test_interpolation_is_exact_for_a_linear_wrench():
    js = joint_stream(n=1000, rate=1000.0)
    ws, a, b = linear_wrench(n=137, rate=137.0)  # another, incommensurate rate
    log = align(js, ws)
    np.testing.assert_allclose(log.wrench, a + b * log.t[:, None], atol=1e-12, rtol=0)
    np.testing.assert_array_equal(log.q, js.q[: log.n_samples])  # joints untouched
    assert log.metadata["alignment"]["wrench_rate"] == pytest.approx(137.0)


def test_wrench_gap_drops_joint_samples_and_splits():
    js = joint_stream(n=1000)
    ws, a, b = linear_wrench(n=1000, rate=1000.0)
    keep = np.ones(1000, bool)
    keep[500:520] = False  # 20 periods missing > 5
    ws = WrenchStream(ws.t[keep], ws.values[keep], ws.axes, "w")
    log = align(js, ws)
    assert log.segments == ((0, 500), (500, 980))  # joints at 0.500 .. 0.519 s fall in the gap
    assert log.metadata["alignment"]["dropped_samples"] == 20
    small = np.ones(1000, bool)
    small[500:503] = False  # 4 periods: interpolated over, no split
    log = align(
        js,
        WrenchStream(
            linear_wrench(1000, 1000.0)[0].t[small],
            linear_wrench(1000, 1000.0)[0].values[small],
            ws.axes,
            "w",
        ),
    )
    assert log.segments == ((0, 1000),)
    np.testing.assert_allclose(log.wrench, a + b * log.t[:, None], atol=1e-12, rtol=0)


def test_uniform_grid_and_clock_offset():
    js = joint_stream(n=1000)
    ws, a, b = linear_wrench(n=1000, rate=800.0, t0=0.1)
    log = align(js, ws, mode="uniform", rate=300.0, clock_offset=-0.1)
    np.testing.assert_allclose(np.diff(log.t), 1 / 300)
    np.testing.assert_allclose(log.wrench, a + b * (log.t[:, None] + 0.1), atol=1e-12, rtol=0)
    # q interpolated linearly between 1 kHz samples: within h^2/8 max|q''| of the true sine
    w = 2 * np.pi * (0.5 + np.arange(3))
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, 3)
    exact = np.sin(w * log.t[:, None] + phase)
    assert np.max(np.abs(log.q - exact)) <= 1e-6 / 8 * w.max() ** 2 + 1e-12
    assert np.max(np.abs(log.q - exact)) > 0  # really interpolated, not copied
    assert log.metadata["alignment"]["rate"] == 300.0


@pytest.mark.parametrize(
    ("t_joint", "pattern"),
    [
        (np.array([0.0, 0.1, 0.1, 0.2]), "duplicate time stamps"),
        (np.array([0.0, 0.2, 0.1, 0.3]), "decreasing time stamps"),
        (np.array([0.0, np.nan, 0.2, 0.3]), "finite"),
    ],
)
def test_bad_stamps_are_log_errors(t_joint, pattern):
    js = JointStream(t_joint, np.zeros((4, 1)), np.zeros((4, 1)), None, None, ("j",), "src.mcap")
    ws = WrenchStream(np.arange(4) * 0.1, np.zeros((4, 1)), ("fx",), "w")
    with pytest.raises(LogError, match=f"src.mcap: .*{pattern}"):
        align(js, ws)


def test_no_overlap_and_bad_options():
    js = joint_stream(n=10)
    ws, _, _ = linear_wrench(n=10, t0=100.0)
    with pytest.raises(LogError, match="do not overlap"):
        align(js, ws)
    with pytest.raises(LogError, match="align must be"):
        align(js, ws, mode="nearest")
    with pytest.raises(LogError, match="max_gap_periods"):
        align(js, ws, max_gap_periods=0.5)
    with pytest.raises(LogError, match="rate"):
        align(js, ws, mode="uniform", rate=-1.0)
