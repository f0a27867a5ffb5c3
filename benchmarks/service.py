"""Benchmark of the service: websocket streaming identification and concurrent uploads.

Starts a real ``ident serve`` (uvicorn) on a loopback port and measures, in the same run:

- **streaming**: samples/s and per-batch latency (send a binary frame of float64 rows, receive
  the estimate it triggers) for ``planar3`` and the 7-DOF Panda, lock-step (one batch in flight)
  and pipelined (the client sends ahead); anchors: the issue's target (>= 20k samples/s, p99 <
  20 ms for the 7-DOF robot) and the same library calls in-process (``StreamSession.process``
  on the same batches, no network, no JSON), as ratios;
- **uploads**: 20 distinct ~1 MB CSV logs uploaded concurrently (validated, hashed, stored)
  against the same 20 uploaded one after the other.

Run: ``.venv/bin/python benchmarks/service.py [--quick] [--no-readme]``; the table goes to
``benchmarks/README.md`` under ``## service``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import httpx
import numpy as np
import websockets

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ident.ingest import Log, write_log  # noqa: E402
from ident.regressors import base_wrench, sensor_rows  # noqa: E402
from ident.robot import load_robot  # noqa: E402

TARGET_RATE = 20_000.0
TARGET_P99_MS = 20.0


def excitation_rows(name: str, duration: float, dt: float = 1e-3, seed: int = 0):
    """Rows ``t, q, dq, wrench`` of a smooth multi-sine motion with its exact base wrench."""
    robot = load_robot(name)
    n = robot.n_joints
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, dt)
    w = 1.0 + 0.37 * np.arange(n) + 0.05 * rng.random(n)
    a = 0.5 / (1 + 0.1 * np.arange(n))
    q = a * (1 - np.cos(np.outer(t, w)))
    dq = a * w * np.sin(np.outer(t, w))
    ddq = a * w**2 * np.cos(np.outer(t, w))
    wrench = sensor_rows(robot, base_wrench(robot, q, dq, ddq)) @ robot.nominal
    wrench += rng.normal(0.0, 0.05, wrench.shape)
    return robot, np.column_stack([t, q, dq, wrench]), (t, q, dq, ddq, wrench)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data_dir: Path) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.ws = f"ws://127.0.0.1:{self.port}/stream/identify"
        cmd = [
            sys.executable,
            "-c",
            "from ident.cli import main; main()",
            "serve",
            "--port",
            str(self.port),
            "--data-dir",
            str(data_dir),
            "--log-level",
            "warning",
        ]
        self.proc = subprocess.Popen(cmd, cwd=ROOT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        raise RuntimeError("server did not start")

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        self.proc.wait(timeout=30)


def percentiles(values_s: list[float]) -> tuple[float, float, float]:
    ms = np.asarray(values_s) * 1e3
    return tuple(float(np.percentile(ms, p)) for p in (50, 90, 99))


async def stream_lockstep(url: str, config: dict, rows: np.ndarray, batch: int):
    latencies = []
    async with websockets.connect(url, max_size=2**26) as ws:
        await ws.send(json.dumps({**config, "report_every": batch}))
        json.loads(await ws.recv())
        # warm-up: one batch (first-call costs are not what a running robot sees)
        await ws.send(rows[:batch].astype("<f8").tobytes())
        await ws.recv()
        start = time.perf_counter()
        for i in range(batch, len(rows) - batch + 1, batch):
            frame = rows[i : i + batch].astype("<f8").tobytes()
            t0 = time.perf_counter()
            await ws.send(frame)
            reply = json.loads(await ws.recv())
            latencies.append(time.perf_counter() - t0)
        elapsed = time.perf_counter() - start
        await ws.send(json.dumps({"type": "end"}))
        final = json.loads(await ws.recv())
    n = len(latencies) * batch
    return n / elapsed, percentiles(latencies), reply, final


async def stream_pipelined(url: str, config: dict, rows: np.ndarray, batch: int):
    async with websockets.connect(url, max_size=2**26) as ws:
        await ws.send(json.dumps({**config, "report_every": batch}))
        json.loads(await ws.recv())
        await ws.send(rows[:batch].astype("<f8").tobytes())
        await ws.recv()
        frames = [
            rows[i : i + batch].astype("<f8").tobytes()
            for i in range(batch, len(rows) - batch + 1, batch)
        ]
        sent: list[float] = []
        latencies: list[float] = []

        async def sender():
            for frame in frames:
                sent.append(time.perf_counter())
                await ws.send(frame)

        start = time.perf_counter()
        task = asyncio.create_task(sender())
        for k in range(len(frames)):
            await ws.recv()
            latencies.append(time.perf_counter() - sent[k])
        await task
        elapsed = time.perf_counter() - start
    return len(frames) * batch / elapsed, percentiles(latencies)


def in_process(robot, config: dict, rows: np.ndarray, batch: int) -> tuple[float, float]:
    """Samples/s of ``StreamSession.process`` on the same batches, and the share of it spent
    forming the regressor rows (``ident.filtering.central_rows``, or
    ``ident.regressors.base_wrench`` when the rows carry accelerations)."""
    from ident.identification import rows as row_building
    from ident_service.streaming import StreamConfig, StreamSession

    session = StreamSession(robot=robot, config=StreamConfig(**{**config, "report_every": batch}))
    session.process(rows[:batch])
    spent = [0.0]
    originals = {  # the names the identification layer's rows call
        (row_building, "central_rows"): row_building.central_rows,
        (row_building, "base_wrench"): row_building.base_wrench,
    }

    def timing(function):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - t0

        return timed

    for (module, name), function in originals.items():
        setattr(module, name, timing(function))
    try:
        start = time.perf_counter()
        count = 0
        for i in range(batch, len(rows) - batch + 1, batch):
            session.check_rows(rows[i : i + batch])
            session.process(rows[i : i + batch])
            count += batch
        elapsed = time.perf_counter() - start
    finally:
        for (module, name), function in originals.items():
            setattr(module, name, function)
    return count / elapsed, spent[0] / elapsed


async def upload_all(url: str, files: list[Path], concurrent: bool):
    async with httpx.AsyncClient(base_url=url, timeout=300) as client:

        async def one(path: Path):
            t0 = time.perf_counter()
            r = await client.post("/logs", files={"file": (path.name, path.read_bytes())})
            r.raise_for_status()
            return time.perf_counter() - t0, r.json()["id"]

        start = time.perf_counter()
        if concurrent:
            results = await asyncio.gather(*(one(p) for p in files))
        else:
            results = [await one(p) for p in files]
        wall = time.perf_counter() - start
    ids = {rid for _, rid in results}
    assert len(ids) == len(files), "every upload must be stored as its own log"
    return wall, percentiles([lat for lat, _ in results])


def make_upload_files(folder: Path, count: int, duration: float) -> list[Path]:
    _, _, (t, q, dq, _ddq, wrench) = excitation_rows("planar3", duration)
    files = []
    for k in range(count):
        log = Log(
            t=t,
            q=q + 1e-6 * k,
            dq=dq,
            wrench=wrench,
            joint_names=("joint1", "joint2", "joint3"),
            axes=("fx", "fy", "tz"),
        )
        path = folder / f"upload_{k:02d}.csv"
        write_log(log, path)
        files.append(path)
    return files


def write_readme(table: str) -> None:
    readme = ROOT / "benchmarks" / "README.md"
    text = readme.read_text() if readme.exists() else "# Benchmarks\n"
    section = "## service\n\n" + table.strip() + "\n"
    pattern = re.compile(r"^## service\n.*?(?=^## |\Z)", re.M | re.S)
    if pattern.search(text):
        text = pattern.sub(section + "\n", text)
    else:
        text = text.rstrip() + "\n\n" + section
    readme.write_text(text.rstrip() + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="shorter streams, fewer uploads")
    parser.add_argument("--no-readme", action="store_true", help="print only")
    parser.add_argument("--repeats", type=int, default=2, help="best of this many runs")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    duration = 6.0 if args.quick else 20.0
    workdir = Path(tempfile.mkdtemp(prefix="ident-bench-"))
    server = Server(workdir / "data")
    lines = []
    try:
        configs = [
            ("rls (Joseph)", (100, 500), {"method": "rls"}),
            (
                "rls (short form)",
                (100, 500),
                {"method": "rls", "options": {"update": "standard"}},
            ),
            (
                "ols (normal eq.)",
                (500,),
                {"method": "ols", "options": {"accumulation": "normal"}},
            ),
            (
                "rls (short form), rows with ddq",
                (100, 500),
                {"method": "rls", "filter": "none", "options": {"update": "standard"}},
            ),
        ]
        lines += [
            "Streaming over `WS /stream/identify` (binary frames of float64 rows, one estimate "
            "message back per batch), one client, a real uvicorn on loopback.",
            "",
            "| robot | estimator | batch | lock-step samples/s | pipelined samples/s "
            "| latency p50 / p90 / p99 ms | "
            "in-process samples/s (rows share) | service / in-process | vs target 20k/s |",
            "|---|---|---:|---:|---:|---|---:|---:|---:|",
        ]
        for name in ("planar3", "panda"):
            robot, filtered_rows, (t, q, dq, ddq, wrench) = excitation_rows(name, duration)
            accel_rows = np.column_stack([t, q, dq, ddq, wrench])
            for label, batches, extra in configs:
                config = {"type": "config", "robot": name, **extra}
                rows = accel_rows if extra.get("filter") == "none" else filtered_rows
                for batch in batches:
                    # best of `repeats` runs: the machine is shared, slow runs measure others
                    runs = [
                        asyncio.run(stream_lockstep(server.ws, config, rows, batch))
                        for _ in range(args.repeats)
                    ]
                    rate, (p50, p90, p99), _, _ = max(runs, key=lambda run: run[0])
                    piped = max(
                        asyncio.run(stream_pipelined(server.ws, config, rows, batch))[0]
                        for _ in range(args.repeats)
                    )
                    local, rows_share = max(
                        in_process(
                            robot, {k: v for k, v in config.items() if k != "type"}, rows, batch
                        )
                        for _ in range(args.repeats)
                    )
                    lines.append(
                        f"| {name} ({robot.n_joints} DOF) | {label} | {batch} | {rate:,.0f} "
                        f"| {piped:,.0f} | {p50:.1f} / {p90:.1f} / {p99:.1f} "
                        f"| {local:,.0f} ({100 * rows_share:.0f}% rows) "
                        f"| {max(rate, piped) / local:.2f} | "
                        f"{max(rate, piped) / TARGET_RATE:.2f} |"
                    )
                    print(lines[-1], flush=True)
        count = 8 if args.quick else 20
        files = make_upload_files(workdir, count, 8.0)
        size_mb = sum(p.stat().st_size for p in files) / 2**20
        wall_c, (c50, _, c99) = asyncio.run(upload_all(server.url, files, concurrent=True))
        # the same bytes again would be deduplicated; shift them so the sequential run stores too
        seq_dir = workdir / "seq"
        seq_dir.mkdir()
        seq_files = []
        for p in files:
            q = seq_dir / p.name
            q.write_bytes(p.read_bytes() + b"\n")
            seq_files.append(q)
        wall_s, _ = asyncio.run(upload_all(server.url, seq_files, concurrent=False))
        lines += [
            "",
            f"Best of {args.repeats} runs per cell. Lock-step: one batch in flight, latency = "
            "send the frame to receive its estimate. "
            "Pipelined: the client sends ahead. In-process: the same `StreamSession.process` "
            'calls without network or JSON; "rows share" is the part of it spent forming the '
            "filtered regressor rows (`ident.filtering.central_rows` called by "
            "`ident.identification.rows`; with ddq in the "
            "rows, `W(q, dq, ddq)` instead), the rest is the "
            "estimator update (RLS: Joseph or short-form covariance update; ols: a full solve "
            "with diagnostics at every report). The client, the server and the rest of the "
            "machine share 2 cores.",
            "",
            f"{count} distinct CSV logs ({size_mb / count:.2f} MB each) uploaded to `POST /logs` "
            "(streamed to disk, hashed, inspected, read back as a Log, stored):",
            "",
            "| uploads | wall s | MB/s | per-upload p50 / p99 s | sequential wall s "
            "| concurrent / sequential speed |",
            "|---:|---:|---:|---|---:|---:|",
            f"| {count} concurrent | {wall_c:.2f} | {size_mb / wall_c:.1f} "
            f"| {c50 / 1e3:.2f} / {c99 / 1e3:.2f} | "
            f"{wall_s:.2f} | {wall_s / wall_c:.2f} |",
            "",
            f"Machine: {os.cpu_count()} cores; load average at the end {os.getloadavg()[0]:.1f} "
            "(other work on the machine inflates the times). Command: "
            "`.venv/bin/python benchmarks/service.py`.",
        ]
        print("\n".join(lines[-7:]))
    finally:
        server.stop()
    table = "\n".join(lines)
    print("\n" + table)
    if not args.no_readme:
        write_readme(table)


if __name__ == "__main__":
    main()
