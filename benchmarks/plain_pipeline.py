"""The plain pipeline: base-wrench identification as a script from kept libraries only.

The anchor of ``benchmarks/startup.py``: what a user would write without ``ident``, run as a
whole process on the same log as ``ident identify``. It does not import ``ident``.

1. Read the log: ``pandas.read_csv`` (wide CSV: ``t``, ``q_<joint>``, ``dq_<joint>``, the
   wrench axes) or, for MCAP, ``mcap``'s reader with the ``mcap_ros2`` decoder
   (``sensor_msgs/msg/JointState`` and ``geometry_msgs/msg/WrenchStamped``, header stamps,
   the wrench interpolated onto the joint stamps).
2. Filter every signal with a zero-phase Butterworth (``scipy.signal.butter`` +
   ``sosfiltfilt``, 4th order, 5 Hz); accelerations by ``numpy.gradient`` of the filtered
   velocities.
3. Per sample, Pinocchio's ``computeJointTorqueRegressor`` of the free-flyer model at rest:
   rows 0-5, negated, are the base wrench regressor (robot on sensor, sensor at the root).
4. Base columns by QR with column pivoting of the stacked regressor of every 10th sample
   (the dependencies between columns hold at every sample), ``lstsq`` on all rows.

Writes ``{"columns", "values", "matrix", "true_values"}`` as JSON: the base parameters
``beta = K pi`` (``K`` = ``matrix``, over the moving links' standard parameters in Pinocchio's
order) and ``K pi`` of the URDF's own parameters.

Run: ``python benchmarks/plain_pipeline.py LOG --urdf datasets/robots/panda.urdf --out b.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.signal

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
TRIM_S = 0.5  # dropped at both ends: the zero-phase filter's edge transients


def read_csv(path: Path, joints: list[str]):
    import pandas as pd

    frame = pd.read_csv(path)
    t = frame["t"].to_numpy(float)
    q = frame[[f"q_{j}" for j in joints]].to_numpy(float)
    dq = frame[[f"dq_{j}" for j in joints]].to_numpy(float)
    return t, q, dq, frame[list(AXES)].to_numpy(float)


def read_mcap(path: Path, joints: list[str]):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    jt, jq, jdq, wt, ww = [], [], [], [], []
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
            topics=["/joint_states", "/base_wrench"]
        ):
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if channel.topic == "/joint_states":
                order = [list(msg.name).index(j) for j in joints]
                jt.append(stamp)
                jq.append(np.asarray(msg.position)[order])
                jdq.append(np.asarray(msg.velocity)[order])
            else:
                f, m = msg.wrench.force, msg.wrench.torque
                wt.append(stamp)
                ww.append((f.x, f.y, f.z, m.x, m.y, m.z))
    t, wt, ww = np.asarray(jt), np.asarray(wt), np.asarray(ww)
    wrench = np.column_stack([np.interp(t, wt, ww[:, k]) for k in range(6)])
    return t - t[0], np.asarray(jq), np.asarray(jdq), wrench


def base_columns(a: np.ndarray, rtol: float = 1e-8):
    """Independent columns and ``K`` with ``a @ x = a[:, cols] @ (K @ x)``, by pivoted QR."""
    r, piv = scipy.linalg.qr(a, mode="r", pivoting=True)
    d = np.abs(np.diag(r))
    b = int(np.sum(d > rtol * d[0]))
    k = np.zeros((b, a.shape[1]))
    k[:, piv[:b]] = np.eye(b)
    k[:, piv[b:]] = scipy.linalg.solve_triangular(r[:b, :b], r[:b, b:])
    return piv[:b], k


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", type=Path)
    parser.add_argument("--urdf", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--cutoff", type=float, default=5.0, help="Butterworth cutoff, Hz")
    args = parser.parse_args()

    model = pin.buildModelFromUrdf(str(args.urdf), pin.JointModelFreeFlyer())
    data = model.createData()
    joints = list(model.names)[2:]  # universe, the free flyer, then the arm's joints
    reader = read_mcap if args.log.suffix.lower() == ".mcap" else read_csv
    t, q, dq, wrench = reader(args.log, joints)

    dt = float(np.median(np.diff(t)))
    sos = scipy.signal.butter(4, args.cutoff, fs=1.0 / dt, output="sos")
    q, dq, wrench = (scipy.signal.sosfiltfilt(sos, x, axis=0) for x in (q, dq, wrench))
    ddq = np.gradient(dq, dt, axis=0)
    keep = slice(int(TRIM_S / dt), t.size - int(TRIM_S / dt))

    n, m = q.shape[1], t[keep].size
    # free-flyer configuration: the base at rest at the origin (x, y, z, quaternion), then q
    pose = np.zeros((m, 7))
    pose[:, 6] = 1.0
    qf = np.hstack([pose, q[keep]])
    vf = np.hstack([np.zeros((m, 6)), dq[keep]])
    af = np.hstack([np.zeros((m, 6)), ddq[keep]])
    rows = np.empty((m, 6, 10 * n))
    for i in range(m):
        y = pin.computeJointTorqueRegressor(model, data, qf[i], vf[i], af[i])
        rows[i] = -y[:6, 10:]  # skip the root body's columns: it does not move
    a = rows.reshape(-1, 10 * n)
    cols, k = base_columns(rows[::10].reshape(-1, 10 * n))
    values = np.linalg.lstsq(a[:, cols], wrench[keep].ravel(), rcond=None)[0]
    pi = np.concatenate([model.inertias[j].toDynamicParameters() for j in range(2, n + 2)])
    args.out.write_text(
        json.dumps(
            {
                "columns": cols.tolist(),
                "values": values.tolist(),
                "matrix": k.tolist(),
                "true_values": (k @ pi).tolist(),
            }
        )
    )


if __name__ == "__main__":
    main()
