"""Benchmark of fleet-scale identification on Dask: one process against a 2-worker cluster.

1. 16 simulated 7-DOF (Panda) logs, 10 s at 1 kHz each (PD+ along an optimized Fourier
   excitation, F/T noise, written as MCAP): samples/s of ``identify`` (read + filtered rows +
   R-factor accumulation + WLS solve) in one process, and of ``identify_on_cluster`` on a
   ``LocalCluster`` of two worker processes (one thread each) on this machine, with the
   estimates compared.
2. The overhead per task: a no-op task's round trip through the scheduler, one merge of two
   accumulations, and the bytes a log's task sends back (its accumulation, not its rows).
3. The scaling model on paper for 100 workers and 10^9 samples, from the measured numbers.

Prints markdown tables; with ``--write`` it replaces the ``## fleet`` section of
``benchmarks/README.md``. Run: ``.venv/bin/python benchmarks/fleet.py [--write] [--quick]
[--logs DIR]`` (``--logs`` keeps the simulated logs there for the next run).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, NamedTuple

import distributed
import numba
import numpy as np

from ident.identification import IdentifyConfig, identify, make_plan, merge_summaries, summarize_log
from ident.identification.distributed import connect, identify_on_cluster
from ident.ingest import read_log, write_log
from ident.robot import load_robot
from ident.simulate.experiments import excitation_run
from ident.simulate.sensors import SensorModel

README = Path(__file__).resolve().parent / "README.md"
NOISE = [0.5, 0.5, 0.5, 0.02, 0.02, 0.02]  # N, N·m: a good 6-axis F/T sensor
METHOD = "wls"
WORKERS, FLEET_SAMPLES, LOG_SAMPLES = 100, 1e9, 1.2e6  # the model: 20-minute logs at 1 kHz


def make_logs(robot, folder: Path, count: int, duration: float) -> list[Path]:
    """``count`` simulated logs in ``folder`` (reused when already there)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(count):
        path = folder / f"panda-{duration:g}s-{i:02d}.mcap"
        if not path.exists():
            run = excitation_run(robot, duration=duration, seed=i, candidates=4,
                                 sensors=SensorModel(wrench_noise=NOISE, seed=100 + i))  # fmt: skip
            write_log(run.log, path)
        paths.append(path)
    return paths


class Timings(NamedTuple):
    """Wall times (s) of every run in one process and on the cluster, their estimates, and
    the cluster's time per task not spent computing (scheduling, transfers, idle workers), s,
    in its best run."""

    single: list[float]
    cluster: list[float]
    est_single: Any
    est_cluster: Any
    idle_per_task: float


def timings(robot, paths, client, repeat: int) -> Timings:
    """Read + identify in this process and identify_on_cluster (the workers read the logs),
    alternated so that both see the same load of this shared machine; the best of each."""
    workers = len(client.scheduler_info(n_workers=-1)["workers"])
    client.gather(client.map(_warm, range(4 * workers), pure=False))  # load ident everywhere
    identify_on_cluster(paths[: 2 * workers], robot, client=client, method=METHOD)
    identify([read_log(p, robot=robot) for p in paths[:2]], robot, method=METHOD)
    single: list[float] = []
    cluster: list[float] = []
    est_single = est_cluster = None
    idle = math.nan
    for _ in range(repeat):
        t0 = time.perf_counter()
        est_single = identify([read_log(p, robot=robot) for p in paths], robot, method=METHOD)
        single.append(time.perf_counter() - t0)
        with distributed.get_task_stream(client) as stream:
            t0 = time.perf_counter()
            est_cluster = identify_on_cluster(paths, robot, client=client, method=METHOD)
            cluster.append(time.perf_counter() - t0)
        if cluster[-1] == min(cluster):
            busy = sum(s["stop"] - s["start"] for r in stream.data for s in r["startstops"]
                       if s["action"] == "compute")  # fmt: skip
            idle = (cluster[-1] * workers - busy) / max(len(stream.data), 1)
    return Timings(single, cluster, est_single, est_cluster, idle)


def _warm(_: int) -> None:
    import ident.identification.distributed  # noqa: F401


def noop_round_trip(client, n: int = 400) -> float:
    """Seconds per trivial task submitted, run and gathered through the scheduler."""
    client.gather(client.map(abs, range(-20, 0), pure=False))  # warm
    t0 = time.perf_counter()
    client.gather(client.map(abs, range(-n, 0), pure=False))
    return (time.perf_counter() - t0) / n


def merge_cost(robot, path) -> tuple[float, int, int]:
    """One merge of two log summaries, s; bytes of a summary (pickled) and of the log's arrays."""
    plan = make_plan(robot, IdentifyConfig(method=METHOD))
    log = read_log(path, robot=robot)
    summary = summarize_log(robot, plan, log)
    merge_summaries(summary, summary)
    t0 = time.perf_counter()
    for _ in range(20):
        merge_summaries(summary, summary)
    per_merge = (time.perf_counter() - t0) / 20
    log_bytes = sum(a.nbytes for a in (log.t, log.q, log.dq, log.wrench) if a is not None)
    return per_merge, len(distributed.protocol.pickle.dumps(summary)), log_bytes


def scaling_model(rate_per_worker: float, noop_s: float, merge_s: float, summary_bytes: int,
                  n_columns: int, n_groups: int) -> list[tuple[str, str, str]]:  # fmt: skip
    """The model for WORKERS workers and FLEET_SAMPLES samples in logs of LOG_SAMPLES."""
    n_logs = math.ceil(FLEET_SAMPLES / LOG_SAMPLES)
    tasks = 2 * n_logs - 1
    depth = math.ceil(math.log2(n_logs))
    waves = math.ceil(n_logs / WORKERS)
    compute = waves * LOG_SAMPLES / rate_per_worker  # the last wave is not full
    rows_bytes = FLEET_SAMPLES * n_groups * n_columns * 8
    return [
        ("logs (20 min at 1 kHz each)", f"{n_logs:,}", f"{FLEET_SAMPLES:.0e} / {LOG_SAMPLES:.1e}"),
        ("tasks", f"{tasks:,}", f"{n_logs:,} logs + {n_logs - 1:,} merges, tree depth {depth}"),
        ("bytes back per task", f"{summary_bytes / 1e3:.1f} kB",
         f"{n_groups} x {n_columns + 1}^2 floats: p x p, independent of the log's length"),
        ("bytes moved in all", f"{tasks * summary_bytes / 1e6:,.0f} MB",
         f"the rows would be {rows_bytes / 1e12:.1f} TB; they never leave their worker"),
        ("compute", f"{compute / 60:.1f} min",
         f"{n_logs:,} logs in {waves} waves of {WORKERS} at {rate_per_worker:,.0f} samples/s "
         "per worker (measured here, one thread each)"),
        ("merge critical path", f"{depth * merge_s * 1e3:.0f} ms",
         f"{depth} levels x {merge_s * 1e3:.1f} ms per merge (measured)"),
        ("scheduler", f"{tasks * noop_s:.1f} s",
         f"{tasks:,} tasks x {noop_s * 1e3:.2f} ms (measured round trip, an upper bound)"),
        ("total", f"{(compute + depth * merge_s + tasks * noop_s) / 60:.1f} min",
         f"vs {FLEET_SAMPLES / rate_per_worker / 3600:.1f} h on one worker"),
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="update benchmarks/README.md")
    parser.add_argument("--quick", action="store_true", help="4 logs of 4 s (not for the README)")
    parser.add_argument("--logs", type=Path, help="folder for the simulated logs (kept)")
    args = parser.parse_args()
    robot = load_robot("panda")
    count, duration = (4, 4.0) if args.quick else (16, 10.0)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.logs or Path(tmp)
        t0 = time.perf_counter()
        paths = make_logs(robot, folder, count, duration)
        simulated = time.perf_counter() - t0
        samples = sum(read_log(p, robot=robot).n_samples for p in paths)
        repeat = 1 if args.quick else 5
        t0 = time.perf_counter()
        with connect("local:2") as client:
            started = time.perf_counter() - t0
            times = timings(robot, paths, client, repeat)
            noop_s = noop_round_trip(client)
        merge_s, summary_bytes, log_bytes = merge_cost(robot, paths[0])
    runs_single, runs_cluster, est_single, est_cluster, overhead = times
    t_single, t_cluster = min(runs_single), min(runs_cluster)
    diff = float(np.max(np.abs(est_cluster.values - est_single.values)
                        / np.abs(est_single.values)))  # fmt: skip
    rate_single, rate_cluster = samples / t_single, samples / t_cluster
    rows = [
        (f"one process: read + identify ({METHOD}), {count} logs x {duration:g} s, "
         f"{samples:,} samples", f"{t_single:.2f} s (runs up to {max(runs_single):.2f})",
         f"{rate_single:,.0f} samples/s"),
        ("LocalCluster, 2 worker processes (1 thread each): the same, alternated with it",
         f"{t_cluster:.2f} s (runs up to {max(runs_cluster):.2f})",
         f"{rate_cluster:,.0f} samples/s ({rate_cluster / rate_single:.2f}x)"),
        ("estimate, cluster vs one process", "max relative difference", f"{diff:.1e}"),
        ("cluster start (2 workers), not in the times above", f"{started:.1f} s", ""),
        (f"overhead per task ({count} logs + {count - 1} merges)", f"{overhead * 1e3:.0f} ms",
         "(wall x workers - compute in the task stream) / tasks"),
        ("no-op task round trip through the scheduler", f"{noop_s * 1e3:.2f} ms", "400 tasks"),
        ("one merge of two accumulations (6 groups, 48 columns)", f"{merge_s * 1e3:.2f} ms", ""),
        ("bytes back per log task (pickled accumulation)", f"{summary_bytes:,} B",
         f"the log's arrays: {log_bytes / 1e6:.1f} MB"),
    ]  # fmt: skip
    table = ["| measurement | value | note |", "|---|---|---|"]
    table += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    p, g = est_single.values.size, len(robot.sensor.axes)
    model = scaling_model(rate_cluster / 2, noop_s, merge_s, summary_bytes, p, g)  # per worker
    table2 = ["| quantity | value | how |", "|---|---|---|"]
    table2 += [f"| {a} | {b} | {c} |" for a, b, c in model]
    load = os.getloadavg()[0]
    header = (
        f"`benchmarks/fleet.py` on {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numpy {np.__version__}, distributed "
        f"{distributed.__version__}{' (quick run)' if args.quick else ''}; best of {repeat}; "
        f"{numba.get_num_threads()} numba threads in the one process, 1 per worker; "
        + (f"logs simulated in {simulated:.0f} s" if simulated > 1 else "logs reused")
        + f"; load average at the end {load:.1f}:"
    )
    text = (
        header + "\n\n" + "\n".join(table) + "\n\n"
        f"Scaling model for {WORKERS} workers and {FLEET_SAMPLES:.0e} samples (Panda, base "
        f"wrench, {METHOD}; a worker's rate: the 2-worker cluster's above, halved). One process "
        "already runs its compiled kernels on both cores and this machine is shared with other "
        "work (see the load), so the ratio of the two varies from run to run; at scale the time "
        "goes as follows:\n\n"
        + "\n".join(table2) + "\n"
    )  # fmt: skip
    print(text)
    if args.write:
        write_section(text)


def write_section(text: str) -> None:
    content = README.read_text() if README.exists() else "# Benchmarks\n"
    section = "## fleet\n\n" + text + "\n"
    if re.search(r"^## fleet\n", content, flags=re.M):
        content = re.sub(r"^## fleet\n.*?(?=^## |\Z)", section, content, flags=re.M | re.S)
    else:
        content = content.rstrip("\n") + "\n\n" + section
    README.write_text(content)


if __name__ == "__main__":
    sys.exit(main())
