"""Benchmark of batch and recursive identification against its anchors, in one run.

1. End-to-end batch identification of a 7-DOF (Panda) log from arrays -- filtered
   acceleration-free rows, constant-memory accumulation, solve -- in samples/s, against the
   same pipeline built from a per-sample Pinocchio loop (``computeJointTorqueRegressor`` of a
   free-flyer model, rows 0-5) plus the same filter on every column and ``numpy.linalg.lstsq``
   on the raw rows. Both estimates are compared, to show it is the same problem.
2. Peak working memory of the pipeline at N = 1e5 and 1e6 samples (tracemalloc, beyond the
   log's own arrays).
3. The physically consistent cvxpy solve on the R factor (p x p) against the same problem on
   the raw rows, N = 1e4.
4. Recursive update throughput for p = 41 (the PUMA 560's base-wrench parameters, 6 axes).

Prints a markdown table; with ``--write`` it replaces the ``## identify`` section of
``benchmarks/README.md``. Run: ``.venv/bin/python benchmarks/identify.py [--write] [--quick]``.
"""

from __future__ import annotations

import argparse
import gc
import platform
import re
import sys
import time
import tracemalloc
from pathlib import Path

import cvxpy as cp
import numpy as np
import pinocchio as pin
import scipy.signal

from ident.baseparams import base_parameters
from ident.dynamics import base_wrench_value
from ident.estimation import GradientLaw, KalmanFilter, RecursiveLeastSquares
from ident.estimation.constrained import (
    CLARABEL_OPTIONS,
    ConstrainedLeastSquares,
    link_parameters_expr,
)
from ident.filtering import DELAY, design, parse_filter
from ident.identification import RowSpec, check_log, identify, iter_rows, make_problem
from ident.ingest.log import Log
from ident.params import PARAMS_PER_LINK
from ident.regressors import sensor_wrench
from ident.robot import load_robot
from ident.robot.urdf import to_pinocchio

README = Path(__file__).resolve().parent / "README.md"
FILTER = "butter:4:5"


def excitation(n, t, seed=0, harmonics=4, f0=0.2, amp=0.8):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(harmonics, n)) * amp / harmonics
    b = rng.normal(size=(harmonics, n)) * amp / harmonics
    w = (2 * np.pi * f0 * np.arange(1, harmonics + 1))[:, None]
    out_q = np.zeros((t.size, n))
    out_dq = np.zeros((t.size, n))
    out_ddq = np.zeros((t.size, n))
    for h in range(harmonics):  # without (N, H, n) temporaries: N = 1e6 stays small
        s, c = np.sin(w[h] * t[:, None]), np.cos(w[h] * t[:, None])
        out_q += a[h] / w[h] * s - b[h] / w[h] * c
        out_dq += a[h] * c + b[h] * s
        out_ddq += -a[h] * w[h] * s + b[h] * w[h] * c
    return out_q, out_dq, out_ddq


def make_log(robot, n_samples, dt=1e-3, seed=0, noise=(0.5, 0.5, 0.5, 0.02, 0.02, 0.02)):
    t = np.arange(n_samples) * dt
    q, dq, ddq = excitation(robot.n_joints, t, seed)
    wrench = np.empty((n_samples, len(robot.sensor.axes)))
    for s in range(0, n_samples, 100_000):
        sl = slice(s, s + 100_000)
        wrench[sl] = sensor_wrench(
            robot, base_wrench_value(robot, robot.nominal, q[sl], dq[sl], ddq[sl])
        )
    rng = np.random.default_rng(seed + 1)
    wrench += rng.normal(size=wrench.shape) * np.asarray(noise)[: wrench.shape[1]]
    return Log(t=t, q=q, dq=dq, ddq=ddq, wrench=wrench, joint_names=robot.joint_names,
               axes=robot.sensor.axes)  # fmt: skip


def ours(robot, log, accumulation="qr"):
    t0 = time.perf_counter()
    est = identify([log], robot, method="ols", spec=RowSpec(form="filtered", filter=FILTER),
                   options={"accumulation": accumulation})  # fmt: skip
    return time.perf_counter() - t0, est


def anchor(robot, log):
    """Per-sample Pinocchio regressor, the same filter on every column, lstsq on raw rows."""
    t0 = time.perf_counter()
    model = to_pinocchio(robot, free_flyer=True)
    data = model.createData()
    bp = base_parameters(robot)
    cols = np.asarray(bp.columns) + PARAMS_PER_LINK  # skip the massless root body
    kcols = np.asarray(bp.known_columns, dtype=int) + PARAMS_PER_LINK
    kvals = np.asarray(bp.known_values)
    sensor = robot.sensor.matrix
    n, k = log.n_samples, sensor.shape[0]
    rows = np.empty((n, k, cols.size))
    known = np.empty((n, k))
    base = np.array([0, 0, 0, 0, 0, 0, 1.0])
    z6 = np.zeros(6)
    for i in range(n):
        y = pin.computeJointTorqueRegressor(
            model, data, np.r_[base, log.q[i]], np.r_[z6, log.dq[i]], np.r_[z6, log.ddq[i]]
        )
        w = -sensor @ y[:6]
        rows[i] = w[:, cols]
        known[i] = w[:, kcols] @ kvals if kcols.size else 0.0
    sos = design(parse_filter(FILTER), log.dt).sos_l
    zi = scipy.signal.sosfilt_zi(sos)
    lr = scipy.signal.sosfilt(sos, rows.reshape(n, -1), axis=0,
                              zi=zi[:, :, None] * rows.reshape(n, -1)[0])[0]  # fmt: skip
    lf = scipy.signal.sosfilt(sos, log.wrench - known, axis=0,
                              zi=zi[:, :, None] * (log.wrench - known)[0])[0]  # fmt: skip
    skip = RowSpec(form="filtered", filter=FILTER).trim_samples(log.dt) - 2 * DELAY
    a = lr.reshape(n, k, -1)[skip:].reshape(-1, cols.size)
    coef = np.linalg.lstsq(a, lf[skip:].ravel(), rcond=None)[0]
    return time.perf_counter() - t0, coef


def peak_memory(robot, n_samples):
    log = make_log(robot, n_samples)
    gc.collect()
    tracemalloc.start()
    identify([log], robot, method="ols", spec=RowSpec(form="filtered", filter=FILTER))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def physical_problem(a_data, z_data, K, n_links, prior, prior_std, weight, standard_known):
    """The physical problem of ConstrainedLeastSquares, on any data matrix (R or raw rows)."""
    b = K.shape[0]
    scale = np.linalg.norm(a_data, axis=0)
    scale[scale == 0] = 1.0
    u = cp.Variable(b)  # unit-norm columns, as the estimator does
    x = cp.multiply(1.0 / scale, u)
    a_data = a_data / scale
    links = [cp.Variable((4, 4), PSD=True) for _ in range(n_links)]
    pi = cp.hstack([link_parameters_expr(J) for J in links])
    energy = float(z_data @ z_data) or 1.0
    objective = cp.sum_squares(a_data @ u - z_data) / energy + weight / pi.size * cp.sum_squares(
        cp.multiply(1.0 / prior_std, pi - prior)
    )
    cons = [x == K @ pi] + [pi[int(c)] == float(v) for c, v in standard_known.items()]
    return cp.Problem(cp.Minimize(objective), cons), x


def cvxpy_comparison(robot, n_samples):
    log = make_log(robot, n_samples)
    spec = RowSpec(form="accel")
    # rows once, for both problems
    problem = make_problem(robot, spec)
    parts = list(iter_rows(robot, check_log(robot, log, spec), spec, problem.reduce))
    a = np.concatenate([p[1] for p in parts])
    y = np.concatenate([p[2] for p in parts])
    K = problem.base.matrix
    t_r = np.inf
    for _ in range(3):  # best of three (accumulation, unconstrained step, cvxpy, Clarabel)
        est = ConstrainedLeastSquares(physical=True, base_matrix=K, prior=robot.nominal,
                                      standard_known=dict(problem.base.known))  # fmt: skip
        t0 = time.perf_counter()
        est.fit(a, y)
        t_r = min(t_r, time.perf_counter() - t0)
    coef_r = est.coef_
    prior, prior_std = est._prior(robot.n_params)
    raw, x = physical_problem(a.reshape(-1, a.shape[2]), y.ravel(), K, robot.n_joints, prior,
                              prior_std, est.prior_weight, dict(problem.base.known))  # fmt: skip
    t0 = time.perf_counter()
    status = []
    for solver, opts in (("CLARABEL", CLARABEL_OPTIONS), ("CLARABEL", {}), ("SCS", {})):
        try:  # the estimator's own fallback chain: tight Clarabel, default Clarabel, SCS
            raw.solve(solver=solver, **opts)
            status.append(f"{solver}: {raw.status}")
            if raw.status in ("optimal", "optimal_inaccurate"):
                break
        except cp.error.SolverError:
            status.append(f"{solver}: failed")
    t_raw = time.perf_counter() - t0
    diff = (
        float(np.max(np.abs(x.value - coef_r)) / np.max(np.abs(coef_r)))
        if x.value is not None
        else float("nan")
    )
    return t_r, t_raw, diff, ", ".join(status), est.status_


def recursive_throughput(p=41, g=6, n=50_000):
    rng = np.random.default_rng(0)
    a = rng.normal(size=(n, g, p))
    y = a @ rng.normal(size=p) + 0.01 * rng.normal(size=(n, g))
    out = {}
    for name, make in [
        ("RLS (Joseph form)", lambda: RecursiveLeastSquares()),
        ("RLS (standard form)", lambda: RecursiveLeastSquares(update="standard")),
        ("Kalman random walk (Joseph)", lambda: KalmanFilter(process_noise=1e-10)),
        ("gradient law (exact, midpoint)", lambda: GradientLaw(gain=1e-3, dt=1e-3)),
    ]:
        make().fit(a[:50], y[:50])  # compile
        best = np.inf
        for _ in range(3):
            est = make()
            t0 = time.perf_counter()
            est.fit(a, y, chunk_size=1000)
            best = min(best, time.perf_counter() - t0)
        out[name] = n / best
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="update benchmarks/README.md")
    parser.add_argument("--quick", action="store_true", help="smaller N (not for the README)")
    args = parser.parse_args()
    robot = load_robot("panda")
    n_e2e = 20_000 if args.quick else 100_000
    rows = []

    log = make_log(robot, n_e2e)
    ours(robot, make_log(robot, 5_000))  # compile the kernels outside the timing
    # best of several runs: the machine is shared, the minimum is the least disturbed
    t_ours, est = min((ours(robot, log) for _ in range(3)), key=lambda r: r[0])
    t_ours_n = min(ours(robot, log, "normal")[0] for _ in range(3))
    t_anchor, coef_anchor = min((anchor(robot, log) for _ in range(2)), key=lambda r: r[0])
    agree = float(np.max(np.abs(est.values - coef_anchor)) / np.max(np.abs(coef_anchor)))
    b = est.values.size
    rows.append((f"batch 7-DOF (Panda, b = {b}) end to end, N = {n_e2e:.0e}, samples/s",
                 f"{n_e2e / t_ours:,.0f} (QR); {n_e2e / t_ours_n:,.0f} (normal eq.)",
                 f"{n_e2e / t_anchor:,.0f} (Pinocchio loop + lstsq)",
                 f"{t_anchor / t_ours:.1f}x; estimates agree to {agree:.1e}"))  # fmt: skip

    sizes = (20_000, 200_000) if args.quick else (100_000, 1_000_000)
    mem = [peak_memory(robot, n) for n in sizes]
    rows.append((f"peak working memory of the pipeline, N = {sizes[0]:.0e} / {sizes[1]:.0e}",
                 f"{mem[0] / 2**20:.1f} MiB / {mem[1] / 2**20:.1f} MiB",
                 "flat in N (within 20 %)",
                 f"{mem[1] / mem[0]:.2f}x from 1e5 to 1e6"))  # fmt: skip

    n_cvx = 2_000 if args.quick else 10_000
    t_r, t_raw, diff, st_raw, st_r = cvxpy_comparison(robot, n_cvx)
    rows.append((f"physically consistent cvxpy fit (Clarabel), N = {n_cvx:.0e}, s",
                 f"{t_r:.2f} on the R factor ({st_r})",
                 f"{t_raw:.2f} on the raw rows ({st_raw})",
                 f"{t_raw / t_r:.0f}x; solutions agree to {diff:.1e}"))  # fmt: skip

    for name, rate in recursive_throughput().items():
        rows.append((f"recursive, p = 41, 6 rows/sample: {name}, samples/s", f"{rate:,.0f}",
                     "50,000 (50x real time at 1 kHz)", f"{rate / 50_000:.2f}x"))  # fmt: skip

    table = ["| measurement | ours | anchor | ratio |", "|---|---|---|---|"]
    table += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    header = (
        f"`benchmarks/identify.py` on {platform.machine()}, {platform.python_version()}, "
        f"numpy {np.__version__}, cvxpy {cp.__version__}, Pinocchio {pin.__version__}"
        f"{' (quick run)' if args.quick else ''}:"
    )
    text = header + "\n\n" + "\n".join(table) + "\n"
    print(text)
    if args.write:
        write_section(text)


def write_section(text: str) -> None:
    content = README.read_text() if README.exists() else "# Benchmarks\n"
    section = "## identify\n\n" + text + "\n"
    if re.search(r"^## identify\n", content, flags=re.M):
        content = re.sub(r"^## identify\n.*?(?=^## |\Z)", section, content, flags=re.M | re.S)
    else:
        content = content.rstrip("\n") + "\n\n" + section
    README.write_text(content)


if __name__ == "__main__":
    sys.exit(main())
