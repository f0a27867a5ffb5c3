"""Batched regressors against a per-sample Pinocchio loop, same states, same run.

Prints a markdown table: microseconds per sample and the speed-up (ours / Pinocchio), for the
base-wrench regressor (Pinocchio: free-flyer model, rows 0-5) and the joint-torque regressor,
with one and with all threads; then the peak memory of accumulating ``W^T W`` in chunks at
N = 1e5 and 1e6 (it must not grow with N).

Run: ``.venv/bin/python benchmarks/regressors.py [--samples 20000]``
"""

from __future__ import annotations

import argparse
import platform
import time
import tracemalloc

import numba
import numpy as np
import pinocchio as pin

from ident.regressors import base_wrench, joint_torque
from ident.robot import load_robot
from ident.robot.urdf import to_pinocchio


def _best_of(fn, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _pinocchio_wrench_loop(robot, q, dq, ddq):
    model = to_pinocchio(robot, free_flyer=True)
    data = model.createData()
    n = len(q)
    # free-flyer configuration prepared outside the timed loop: base at identity, at rest
    qf = np.hstack([np.tile([0, 0, 0, 0, 0, 0, 1.0], (n, 1)), q])
    vf = np.hstack([np.zeros((n, 6)), dq])
    af = np.hstack([np.zeros((n, 6)), ddq])
    out = np.empty((n, 6, robot.n_params))

    def run():
        for k in range(n):
            y = pin.computeJointTorqueRegressor(model, data, qf[k], vf[k], af[k])
            out[k] = -y[:6, 10:]

    return run, out


def _pinocchio_torque_loop(robot, q, dq, ddq):
    model = to_pinocchio(robot)
    data = model.createData()
    out = np.empty((len(q), robot.n_joints, robot.n_params))

    def run():
        for k in range(len(q)):
            out[k] = pin.computeJointTorqueRegressor(model, data, q[k], dq[k], ddq[k])

    return run, out


def _states(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    k = robot.n_joints
    return rng.uniform(-2, 2, (n, k)), rng.normal(size=(n, k)), rng.normal(size=(n, k))


def _chunked_accumulation_peak(robot, total: int, chunk: int = 8192) -> float:
    """Peak traced memory (MB) of accumulating W^T W over ``total`` samples in chunks."""
    rng = np.random.default_rng(1)
    k = robot.n_joints
    tracemalloc.start()
    normal = np.zeros((robot.n_params, robot.n_params))
    for start in range(0, total, chunk):
        m = min(chunk, total - start)
        q = rng.uniform(-2, 2, (m, k))
        w = base_wrench(robot, q, rng.normal(size=(m, k)), rng.normal(size=(m, k))).reshape(
            -1, robot.n_params
        )
        normal += w.T @ w
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20000)
    args = parser.parse_args()
    n = args.samples
    threads = numba.config.NUMBA_NUM_THREADS
    print(
        f"machine: {platform.processor() or platform.machine()}, {threads} threads, "
        f"numpy {np.__version__}, pinocchio {pin.__version__}, N = {n}\n"
    )
    print(
        "| robot | regressor | Pinocchio loop (us/sample) | ours 1 thread | ours "
        f"{threads} threads | speed-up 1 thread | speed-up {threads} threads | max rel. diff |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name in ("planar3", "ur5", "panda"):
        robot = load_robot(name)
        q, dq, ddq = _states(robot, n)
        for label, ours, anchor in (
            ("base wrench W", base_wrench, _pinocchio_wrench_loop),
            ("joint torque Y", joint_torque, _pinocchio_torque_loop),
        ):
            ours(robot, q[:10], dq[:10], ddq[:10])  # compile / load the cache
            run, expected = anchor(robot, q, dq, ddq)
            t_pin = _best_of(run, repeats=2)
            numba.set_num_threads(1)
            buffer = np.empty_like(expected)  # both sides write into a ready buffer
            t_one = _best_of(lambda: ours(robot, q, dq, ddq, out=buffer))  # noqa: B023
            numba.set_num_threads(threads)
            t_all = _best_of(lambda: ours(robot, q, dq, ddq, out=buffer))  # noqa: B023
            got = ours(robot, q, dq, ddq)
            diff = np.abs(got - expected).max() / np.abs(expected).max()
            print(
                f"| {name} ({robot.n_joints} DOF) | {label} | {1e6 * t_pin / n:.2f} | "
                f"{1e6 * t_one / n:.3f} | {1e6 * t_all / n:.3f} | {t_pin / t_one:.1f}x | "
                f"{t_pin / t_all:.1f}x | {diff:.1e} |"
            )
    print("\n| robot | accumulate W^T W in chunks of 8192 | peak traced memory (MB) |")
    print("|---|---:|---:|")
    robot = load_robot("panda")
    for total in (100_000, 1_000_000):
        print(
            f"| panda (7 DOF) | N = {total:.0e} | {_chunked_accumulation_peak(robot, total):.1f} |"
        )


if __name__ == "__main__":
    main()
