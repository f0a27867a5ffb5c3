"""Benchmark of streaming identification in process: samples/s of ``StreamIdentifier``.

The library's streaming path (:class:`ident.identification.StreamIdentifier`, what the
websocket runs per batch) fed batches of a 7-DOF Panda and the planar arm: the filtered,
acceleration-free wrench rows (the default filter) formed sample by sample and the recursive
estimator updated per sample, RLS (Joseph and short form) and the Kalman filter, batches of
100 to 500 samples, on one core (one BLAS thread; the kernels are serial).

Anchor, in the same run: the same per-sample recursion written in numpy the way a user would
(``K = P A^T (A P A^T + R)^-1``, ``x += K e``, ``P = (I - K A) P (I - K A)^T + K R K^T``, one
sample's g rows at a time)
on the same regressor rows, prepared outside its timed loop (so the anchor's figure is the
estimator alone, ours forms the rows too). Both estimates are compared at the end.

Run: ``.venv/bin/python benchmarks/streaming.py [--seconds S] [--no-readme]``; the table goes to
``benchmarks/README.md`` under ``## streaming``.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
TARGET = 100_000.0  # samples/s per core, 7-DOF robot

from ident.identification import StreamIdentifier  # noqa: E402
from service import excitation_rows  # noqa: E402  (benchmarks/service.py)

CASES = (
    ("rls", {"update": "joseph"}, "rls (Joseph)"),
    ("rls", {"update": "standard"}, "rls (short form)"),
    ("kalman", {"update": "joseph", "process_noise": 1e-10}, "kalman (Joseph)"),
)
BATCHES = (100, 200, 500)


def excitation(name: str, seconds: float):
    """``robot, t, q, dq, wrench`` of the service benchmark's multi-sine motion (exact base
    wrench plus noise, 1 kHz)."""
    robot, _, (t, q, dq, _, wrench) = excitation_rows(name, seconds)
    return robot, t, q, dq, wrench


def ours(robot, method, options, batch, t, q, dq, wrench):
    """Samples/s of StreamIdentifier.feed + report per batch (after one warm-up batch)."""
    warm = StreamIdentifier(robot, method=method, options=options)  # kernels loaded, rows fit
    warm.feed(t[:2000], q[:2000], dq[:2000], wrench[:2000])
    warm.report()
    stream = StreamIdentifier(robot, method=method, options=options)
    stream.feed(t[:batch], q[:batch], dq[:batch], wrench[:batch])
    stream.report()
    start = time.perf_counter()
    count = 0
    for i in range(batch, t.size - batch + 1, batch):
        sl = slice(i, i + batch)
        stream.feed(t[sl], q[sl], dq[sl], wrench[sl])
        stream.report()
        count += batch
    elapsed = time.perf_counter() - start
    return count / elapsed, stream


def captured_rows(robot, t, q, dq, wrench):
    """The regressor rows (N, g, p) and targets (N, g) the stream fits, as it forms them."""
    stream = StreamIdentifier(robot, method="rls")
    seen = []
    fit = stream._fit

    def keep(rows):
        seen.append((np.array(rows.a), np.array(rows.y)))
        fit(rows)

    stream._fit = keep
    stream.feed(t, q, dq, wrench)
    return np.concatenate([a for a, _ in seen]), np.concatenate([y for _, y in seen])


def numpy_rls(a, y, noise_var, covariance=1e6):
    """The plain per-sample RLS in numpy, Joseph form (the short form overflows on the Panda's
    rows in numpy); returns samples/s and the estimate."""
    n, _, p = a.shape
    x = np.zeros(p)
    cov = np.eye(p) * covariance
    r = np.diag(noise_var)
    eye = np.eye(p)
    start = time.perf_counter()
    for k in range(n):
        ak = a[k]
        pa = cov @ ak.T
        gain = np.linalg.solve(ak @ pa + r, pa.T).T
        x += gain @ (y[k] - ak @ x)
        m = eye - gain @ ak
        cov = m @ cov @ m.T + gain @ r @ gain.T
    return n / (time.perf_counter() - start), x


def table(seconds: float) -> tuple[list[str], dict]:
    lines = [
        "| robot | estimator | batch | ours samples/s | plain numpy RLS samples/s | ratio | "
        "vs target 100k/s |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    worst_panda = np.inf
    agreement = {}
    for name in ("panda", "planar3"):
        robot, t, q, dq, wrench = excitation(name, seconds)
        a, y = captured_rows(robot, t, q, dq, wrench)
        noise = np.ones(a.shape[1])
        anchor, x_plain = numpy_rls(a, y, noise)
        for method, options, label in CASES:
            for batch in BATCHES:
                rate, stream = ours(robot, method, options, batch, t, q, dq, wrench)
                if method == "rls" and batch == BATCHES[0]:  # the same recursion, same prior
                    got = np.asarray(stream.report().values)
                    agreement[(name, label)] = float(
                        np.linalg.norm(got - x_plain) / np.linalg.norm(x_plain)
                    )
                if name == "panda":
                    worst_panda = min(worst_panda, rate)
                lines.append(
                    f"| {name} ({robot.n_joints} DOF) | {label} | {batch} | {rate:,.0f} | "
                    f"{anchor:,.0f} | {rate / anchor:.1f}x | {rate / TARGET:.2f} |"
                )
    return lines, {"worst_panda": worst_panda, "agreement": agreement}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="stream length, s at 1 kHz")
    parser.add_argument("--no-readme", action="store_true", help="print only")
    args = parser.parse_args()
    with threadpool_limits(1):
        lines, facts = table(args.seconds)
    load = os.getloadavg()[0]
    agreement = ", ".join(f"{r} {e}: {v:.1e}" for (r, e), v in facts["agreement"].items())
    text = "\n".join(
        [
            "## streaming",
            "",
            f"machine: {platform.machine()}, {os.cpu_count()} cores, one BLAS thread, "
            f"numpy {np.__version__}; {args.seconds:g} s streams at 1 kHz; load average "
            f"{load:.1f} at the end",
            "",
            *lines,
            "",
            "Command: `.venv/bin/python benchmarks/streaming.py`. Ours: "
            "`StreamIdentifier.feed` + `report` per batch (the filtered wrench rows formed "
            "sample by sample, the default filter, then the recursive estimator; what the "
            "websocket runs per frame, without the network: its lock-step figures are in "
            "`## service`). The anchor: a per-sample RLS in numpy (Joseph form) on the same "
            "rows, formed beforehand (the estimator alone). Relative difference of the "
            f"estimates (RLS, short form and Joseph, against the anchor's): {agreement}. "
            "Slowest Panda case: "
            f"{facts['worst_panda']:,.0f} samples/s (target 100k).",
            "",
        ]
    )
    print(text)
    if not args.no_readme:
        readme = ROOT / "benchmarks" / "README.md"
        body = readme.read_text()
        pattern = re.compile(r"## streaming\n.*?(?=\n## |\Z)", re.S)
        body = (
            pattern.sub(text.rstrip() + "\n", body)
            if pattern.search(body)
            else (body.rstrip() + "\n\n" + text)
        )
        readme.write_text(body)


if __name__ == "__main__":
    main()
