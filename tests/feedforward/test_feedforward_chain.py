"""Files that chain (issue 19, item 4): every trajectory file ``ident excite`` writes is a
``--trajectory`` of ``ident feedforward`` and ``ident simulate``, its q, dq, ddq used as
written (not differentiated again)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from ident import feedforward as ff
from ident.baseparams import base_parameters
from ident.cli import app
from ident.estimation.estimate import Estimate
from ident.ingest import read_log
from ident.ingest.trajectory_files import read_trajectory
from ident.robot import planar3
from ident.robot.urdf import to_pinocchio

runner = CliRunner()
TINY = ["--duration", "2", "--harmonics", "3", "--iterations", "3", "--criterion-rate", "20"]


def _invoke(*args: str) -> str:
    result = runner.invoke(app, list(args))
    assert result.exit_code == 0, result.output
    return result.output


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """ident excite's two formats of one design, and the true wrench-model estimate."""
    folder = tmp_path_factory.mktemp("chain")
    for name, fmt in (("traj.csv", "csv"), ("traj.yaml", "ros2")):
        _invoke("excite", "--robot", "planar3", *TINY, "--seed", "2", "--format", fmt,
                "--out", str(folder / name), "--quiet")  # fmt: skip
    robot = planar3()
    bp = base_parameters(robot)
    Estimate(
        robot="planar3", robot_name="planar3", joint_names=robot.joint_names,
        axes=robot.sensor.axes, model="wrench", names=[f"beta{j + 1}" for j in range(bp.n_base)],
        expressions=bp.names, values=bp.values(robot.nominal), std=np.zeros(bp.n_base),
        covariance=None, method="true", known=dict(robot.known), base_matrix=bp.matrix,
    ).to_json(folder / "est.json")  # fmt: skip
    return folder


def _table(path):
    lines = path.read_text().splitlines()
    cols = lines[0].split(",")
    data = np.loadtxt(lines[1:], delimiter=",")
    pick = lambda p: data[:, [cols.index(f"{p}_joint{i}") for i in (1, 2, 3)]]  # noqa: E731
    return data[:, 0], pick("q_d"), pick("dq_d"), pick("ddq_d"), pick("tau_ff")


def _rnea(q, dq, ddq):
    model = to_pinocchio(planar3())
    data = model.createData()
    return np.array([pin.rnea(model, data, *s) for s in zip(q, dq, ddq, strict=True)])


@pytest.mark.parametrize("name", ["traj.csv", "traj.yaml"])
def test_feedforward_takes_every_trajectory_file_of_excite(files, name):
    out = files / f"table_{name}.csv"
    _invoke("feedforward", str(files / "est.json"), "--robot", "planar3",
            "--trajectory", str(files / name), "--out", str(out))  # fmt: skip
    written = read_trajectory(files / name)
    t, q, dq, ddq, tau = _table(out)
    # the file's own samples, every digit: velocities and accelerations not re-derived
    np.testing.assert_array_equal(t, written.t)
    np.testing.assert_array_equal(q, written.q)
    np.testing.assert_array_equal(dq, written.dq)
    np.testing.assert_array_equal(ddq, written.ddq)
    exact = _rnea(q, dq, ddq)
    np.testing.assert_allclose(tau, exact, rtol=0, atol=1e-10 * np.abs(exact).max())


def test_the_two_formats_give_the_same_table_and_a_rate_resamples_through_the_samples(files):
    tables = {}
    for name in ("traj.csv", "traj.yaml"):
        out = files / f"same_{name}.csv"
        _invoke("feedforward", str(files / "est.json"), "--robot", "planar3",
                "--trajectory", str(files / name), "--out", str(out))  # fmt: skip
        tables[name] = _table(out)
    for a, b in zip(tables["traj.csv"][1:], tables["traj.yaml"][1:], strict=True):
        np.testing.assert_array_equal(a, b)  # the YAML's stamps: whole nanoseconds
    # --rate: the quintic Hermite of (q, dq, ddq), through the samples; 500 Hz on a 1 kHz file
    out = files / "half.csv"
    _invoke("feedforward", str(files / "est.json"), "--robot", "planar3", "--trajectory",
            str(files / "traj.csv"), "--rate", "500", "--out", str(out))  # fmt: skip
    t, q, dq, ddq, _ = _table(out)
    written = read_trajectory(files / "traj.csv")
    assert t.size == (written.t.size + 1) // 2
    for got, want in ((q, written.q), (dq, written.dq), (ddq, written.ddq)):
        np.testing.assert_allclose(got, want[::2], rtol=0, atol=1e-12 * np.abs(want).max())


def test_the_python_api_reads_them_too(files):
    desired = ff.trajectory_from_file(files / "traj.yaml", planar3())
    written = read_trajectory(files / "traj.yaml")
    np.testing.assert_array_equal(desired.ddq, written.ddq)


def test_a_position_table_is_still_differentiated(files):
    written = read_trajectory(files / "traj.csv")
    table = files / "positions.csv"
    table.write_text("t,joint1,joint2,joint3\n" + "\n".join(
        ",".join(repr(float(v)) for v in (t, *q)) for t, q in zip(written.t, written.q, strict=True)
    ))  # fmt: skip
    desired = ff.trajectory_from_file(table, planar3())
    np.testing.assert_allclose(desired.q, written.q, rtol=0, atol=1e-15)  # through the samples
    assert np.abs(desired.ddq - written.ddq).max() <= 1e-3 * np.abs(written.ddq).max()


def test_simulate_tracks_every_trajectory_file_of_excite(files):
    logs = {}
    for name in ("traj.csv", "traj.yaml"):
        out = files / f"sim_{name}.csv"
        printed = _invoke("simulate", "--trajectory", str(files / name), "--duration", "1",
                          "--out", str(out))  # fmt: skip
        assert "tracking error" in printed
        logs[name] = read_log(out)
    a, b = logs["traj.csv"], logs["traj.yaml"]
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.wrench, b.wrench, rtol=0, atol=1e-6 * np.abs(a.wrench).max())


def test_resampling_reproduces_quintics_exactly():
    """Between the samples, the quintic Hermite of (q, dq, ddq): a quintic comes back."""
    from ident.excitation.samples import TrajectorySamples

    t = np.linspace(0.0, 1.0, 11)
    poly = np.polynomial.Polynomial([0.3, 1.0, 0.0, -2.0, 0.5, 1.0])
    samples = TrajectorySamples(
        t, *(np.column_stack([poly.deriv(k)(t)] * 3) for k in range(3)), planar3().joint_names
    )
    desired = ff.sampled_trajectory(samples, planar3(), rate=1000.0)
    for k, got in enumerate((desired.q, desired.dq, desired.ddq)):
        want = poly.deriv(k)(desired.t)
        np.testing.assert_allclose(got[:, 0], want, rtol=0, atol=1e-13 * np.abs(want).max())
