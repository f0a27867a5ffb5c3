"""Benchmark the ingestion layer against its anchors, in one run.

* MCAP: a ROS 2 bag with 100k ``sensor_msgs/msg/JointState`` (7 joints, position, velocity,
  effort) and 100k ``geometry_msgs/msg/WrenchStamped`` messages (zstd chunks) into an aligned
  ``Log`` with :func:`ident.ingest.read_log`, against a loop over mcap-ros2-support's
  ``iter_decoded_messages`` that only collects the same fields into numpy arrays.
* CSV: a 1e6-row wide log (t, 7 q, 7 dq, 6 axes) into a ``Log``, against ``pandas.read_csv``
  with its defaults (which only parses, no validation, no Log).
* Memory: the peak resident memory of a fresh process reading a ~1 GB MCAP, next to the size
  of the Log it returns and that of a process reading the small file (imports, numba).

Run::

    .venv/bin/python benchmarks/ingest.py            # prints the table, updates README.md
    .venv/bin/python benchmarks/ingest.py --quick    # smaller files, no 1 GB run, no README

The table goes into ``benchmarks/README.md`` under ``## ingest`` (only that section is
replaced).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ident.ingest import JointStream, WrenchStream, read_log, write_csv, write_mcap_streams
from ident.ingest.align import align

HERE = Path(__file__).resolve().parent
NAMES = tuple(f"panda_joint{i + 1}" for i in range(7))


def _streams(n: int, seed: int = 0) -> tuple[JointStream, WrenchStream]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    q = rng.normal(size=(n, 7))
    js = JointStream(t, q, rng.normal(size=(n, 7)), None, rng.normal(size=(n, 7)), NAMES, "bench")
    ws = WrenchStream(
        t + 0.0003, rng.normal(size=(n, 6)), ("fx", "fy", "fz", "tx", "ty", "tz"), "bench"
    )
    return js, ws


def make_mcap(path: Path, n: int, batch: int = 200_000) -> None:
    """An MCAP with n JointState and n WrenchStamped messages, written batch by batch."""
    if n <= batch:
        write_mcap_streams(path, *_streams(n), time_origin_ns=1_767_225_600_000_000_000)
        return
    # Big files: one stream of messages through one writer, generated in batches.
    from mcap.writer import CompressionType, Writer

    from ident.ingest.mcap.cdr import encode_joint_states, encode_wrench_stamped
    from ident.ingest.mcap.ros_types import JOINT_STATE, MSGDEFS, WRENCH_STAMPED

    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="ident benchmark")
        cj = w.register_channel(
            "/joint_states",
            "cdr",
            w.register_schema(JOINT_STATE, "ros2msg", MSGDEFS[JOINT_STATE].encode()),
        )
        cw = w.register_channel(
            "/base_wrench",
            "cdr",
            w.register_schema(WRENCH_STAMPED, "ros2msg", MSGDEFS[WRENCH_STAMPED].encode()),
        )
        for lo in range(0, n, batch):
            m = min(batch, n - lo)
            js, ws = _streams(m, seed=lo)
            stamps = 1_767_225_600_000_000_000 + (lo + np.arange(m)) * 1_000_000
            jp = encode_joint_states(stamps, NAMES, js.q, js.dq, js.tau)
            wp = encode_wrench_stamped(stamps + 300_000, ws.values)
            for i in range(m):
                s = int(stamps[i])
                w.add_message(cj, s, jp[i], s)
                w.add_message(cw, s + 300_000, wp[i], s + 300_000)
        w.finish()


def anchor_mcap(path: Path) -> int:
    """mcap-ros2-support: decode every message, collect the fields a Log needs."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    stamps_j, pos, vel, eff, stamps_w, wrench = [], [], [], [], [], []
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if channel.topic == "/joint_states":
                stamps_j.append(stamp)
                pos.append(msg.position)
                vel.append(msg.velocity)
                eff.append(msg.effort)
            else:
                stamps_w.append(stamp)
                f, m = msg.wrench.force, msg.wrench.torque
                wrench.append((f.x, f.y, f.z, m.x, m.y, m.z))
    arrays = [np.array(a) for a in (stamps_j, pos, vel, eff, stamps_w, wrench)]
    return len(arrays[0]) + len(arrays[4])


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


class Timing(NamedTuple):
    """Median wall and CPU (user + system, all threads of this process) times, s."""

    wall: float
    cpu: float


def alternated(cases: dict, repeats: int) -> dict[str, Timing]:
    """Medians of ``repeats`` calls of each case, their order alternating between repeats."""
    got: dict[str, list[tuple[float, float]]] = {name: [] for name in cases}
    for r in range(repeats):
        for name in cases if r % 2 == 0 else reversed(list(cases)):
            wall, cpu = time.perf_counter(), time.process_time()
            cases[name]()
            got[name].append((time.perf_counter() - wall, time.process_time() - cpu))
    return {
        name: Timing(*(float(np.median([t[i] for t in ts])) for i in range(2)))
        for name, ts in got.items()
    }


_CHILD = """
import json, sys, time
from ident.ingest import read_log
start = time.perf_counter()
log = read_log(sys.argv[1])
elapsed = time.perf_counter() - start
size = sum(a.nbytes for a in (log.t, log.q, log.dq, log.wrench) if a is not None)
size += 0 if log.tau is None else log.tau.nbytes
# VmHWM: this process's peak RSS (ru_maxrss would include the parent's, kept across exec)
peak = next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM"))
print(json.dumps({"peak_kb": peak, "log_bytes": size, "samples": log.n_samples,
                  "seconds": elapsed}))
"""


def peak_memory(path: Path) -> dict:
    """Peak RSS of a fresh interpreter that reads ``path`` into a Log."""
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path)], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _csv_log(n: int):
    js, ws = _streams(n)
    js = JointStream(js.t, js.q, js.dq, None, None, js.names, "bench")
    return align(js, WrenchStream(js.t, ws.values, ws.axes, "bench"), same_stamps=True)


def run(quick: bool) -> tuple[list[list[str]], list[str]]:
    n_mcap = 20_000 if quick else 100_000
    n_csv = 100_000 if quick else 1_000_000
    rows, notes = [], []
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        small = folder / "small.mcap"
        make_mcap(small, 1000)
        read_log(small)  # load the numba kernels from their cache (or compile them once)
        path = folder / "bench.mcap"
        make_mcap(path, n_mcap)
        messages = 2 * n_mcap
        ours, log = _best(lambda: read_log(path), 3)
        assert log.n_samples >= n_mcap - 1
        anchor, count = _best(lambda: anchor_mcap(path), 1)
        assert count == messages
        size = path.stat().st_size / 1e6
        rows.append(
            [
                f"MCAP -> Log, {n_mcap // 1000}k JointState (7 joints) + {n_mcap // 1000}k "
                f"WrenchStamped ({size:.0f} MB, zstd)",
                f"{ours:.3f} s",
                f"{anchor:.2f} s (mcap-ros2-support iter_decoded_messages loop)",
                f"{anchor / ours:.0f}x",
                f"{messages / ours / 1e6:.2f} M msg/s (anchor "
                f"{messages / anchor / 1e3:.0f} k msg/s)",
            ]
        )
        csv_path = folder / "bench.csv"
        write_csv(_csv_log(n_csv), csv_path)
        import pandas as pd

        read_log(csv_path)  # warm-up: imports, page cache
        times = alternated(
            {"ours": lambda: read_log(csv_path), "pandas": lambda: pd.read_csv(csv_path)}, 5
        )
        ours, anchor = times["ours"], times["pandas"]
        rows.append(
            [
                f"CSV -> Log, {n_csv:.0e} rows x 21 columns "
                f"({csv_path.stat().st_size / 1e6:.0f} MB)",
                f"{ours.wall:.2f} s ({ours.cpu:.2f} s CPU)",
                f"{anchor.wall:.2f} s ({anchor.cpu:.2f} s CPU) (pandas.read_csv defaults)",
                f"{anchor.wall / ours.wall:.2f}x ({anchor.cpu / ours.cpu:.2f}x CPU)",
                f"{n_csv / ours.wall / 1e6:.2f} M rows/s; medians of 5 alternated pairs; ours "
                "is pandas.read_csv (C engine) behind the column-map and validation layer",
            ]
        )
        if not quick:
            per_message = path.stat().st_size / messages
            n_big = int(1e9 / per_message / 2)
            big = folder / "big.mcap"
            make_mcap(big, n_big)
            base = peak_memory(small)
            got = peak_memory(big)
            gb = big.stat().st_size / 1e9
            extra = got["peak_kb"] / 1e3 - base["peak_kb"] / 1e3 - got["log_bytes"] / 1e6
            rows.append(
                [
                    f"peak memory, {gb:.2f} GB MCAP ({2 * n_big / 1e6:.1f} M messages)",
                    f"{got['peak_kb'] / 1e3:.0f} MB peak RSS ({got['seconds']:.1f} s)",
                    f"{base['peak_kb'] / 1e3:.0f} MB for a 2000-message file",
                    f"{got['peak_kb'] / 1e3 / (gb * 1e3):.2f} x file size",
                    f"the Log itself is {got['log_bytes'] / 1e6:.0f} MB; peak - baseline - "
                    f"Log = {extra:.0f} MB",
                ]
            )
    return rows, notes


def table(rows: list[list[str]]) -> str:
    head = ["case", "ours", "anchor", "speed-up", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def update_readme(text: str) -> None:
    path = HERE / "README.md"
    section = f"## ingest\n\n{text}\n"
    if not path.exists():
        path.write_text("# Benchmarks\n\n" + section)
        return
    old = path.read_text()
    start = old.find("\n## ingest\n")
    if start < 0:
        path.write_text(old.rstrip("\n") + "\n\n" + section)
        return
    end = old.find("\n## ", start + 1)
    rest = "" if end < 0 else old[end:]
    path.write_text(old[: start + 1] + section + rest)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="small files, no 1 GB memory run")
    parser.add_argument("--no-readme", action="store_true", help="do not update README.md")
    args = parser.parse_args()
    rows, notes = run(args.quick)
    text = table(rows)
    text += (
        '\n\nCommand: `.venv/bin/python benchmarks/ingest.py`. MCAP: "ours" is the best of 3 '
        "reads into a validated, aligned `Log` (wrench interpolated onto the joint stamps); the "
        "anchor decodes each message with mcap-ros2-support and only collects the fields. CSV: "
        "medians of 5 reads into a validated `Log` alternating with 5 `pandas.read_csv` calls "
        "with its defaults (which only parse), in the same process. Memory is the peak "
        "resident set (`VmHWM`) of a fresh process that reads the file."
    )
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    notes.append(f"Load average at the end of the run: {load:.1f} on {os.cpu_count()} cores.")
    for note in notes:
        text += f"\n\n{note}"
    print(text)
    if not (args.quick or args.no_readme):
        update_readme(text)


if __name__ == "__main__":
    main()
