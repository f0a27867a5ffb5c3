"""Benchmark of speed as a user feels it: whole processes, start-up included.

1. Generates a 20 s, 7-DOF (bundled Panda), 1 kHz log with the project's simulator (PD+ with
   the online estimator along a Fourier excitation, wrench noise 0.5 N / 0.02 N·m), keeps
   time, joint positions, velocities and the base wrench (no accelerations, no torques) and
   writes it as MCAP and as CSV into a temporary folder.
2. Times whole processes, in pairs whose order alternates between repeats (medians):
   ``ident identify LOG --robot panda --out est.json --quiet`` against the plain pipeline
   (``benchmarks/plain_pipeline.py``: pandas or mcap + mcap_ros2, scipy zero-phase Butterworth
   on every signal, a per-sample Pinocchio regressor loop, pivoted QR, lstsq) on the same
   file, for the MCAP and the CSV log; both estimates are compared (the same problem). ident
   runs with its kernels compiled ahead of time (``ident compile``, as ``make setup`` runs it,
   timed once) and, alternated with it, with numba's JIT (``IDENT_NO_AOT=1``).
3. ``ident --help``, and the import time of each heavy dependency on the identify path, each
   in a fresh process (median time of ``python -c "import X"`` minus that of
   ``python -c pass``), with whether ``ident --help`` and ``ident identify`` import it today
   (``python -X importtime``).

Wall and CPU (user + system) times of every process are recorded: on a shared machine the
wall times grow with the load much more than the CPU times.

Prints a markdown table; with ``--write`` it replaces the ``## startup`` section of
``benchmarks/README.md``. Run: ``.venv/bin/python benchmarks/startup.py [--write] [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
README = HERE / "README.md"
URDF = REPO / "datasets" / "robots" / "panda.urdf"
PLAIN = HERE / "plain_pipeline.py"
NOISE = (0.5, 0.5, 0.5, 0.02, 0.02, 0.02)
JIT = {"IDENT_NO_AOT": "1"}  # the kernels JIT-compiled by numba, not the ahead-of-time extension
MODULES = (
    "scipy.signal",
    "scipy.stats",
    "scipy.linalg",
    "cvxpy",
    "matplotlib.pyplot",
    "numba",
    "pinocchio",
    "pandas",
    "mcap.reader",
    "mcap_ros2.decoder",
    "rich",
    "typer",
    "ident",
    "ident.cli",
)


class Timing(NamedTuple):
    """One whole process: wall time and CPU time (user + system, all its threads), s."""

    wall: float
    cpu: float


def make_logs(folder: Path, duration: float) -> dict[str, Path]:
    """The simulated Panda log without accelerations or torques, as ``.mcap`` and ``.csv``."""
    from ident.ingest import Log, write_log
    from ident.robot import load_robot
    from ident.simulate import SensorModel
    from ident.simulate.experiments import excitation_run

    run = excitation_run(
        load_robot("panda"),
        duration=duration,
        sensors=SensorModel(wrench_noise=list(NOISE), seed=1),
    ).log
    log = Log(t=run.t, q=run.q, dq=run.dq, wrench=run.wrench, joint_names=run.joint_names,
              axes=run.axes, metadata=run.metadata)  # fmt: skip
    paths = {fmt: folder / f"panda.{fmt}" for fmt in ("mcap", "csv")}
    for path in paths.values():
        write_log(log, path)
    return paths


def env() -> dict[str, str]:
    """The environment of the timed processes: this tree's ``ident`` first on the path."""
    out = dict(os.environ)
    out["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), out.get("PYTHONPATH")]))
    return out


def run(cmd: list[str], extra: dict[str, str] | None = None) -> Timing:
    """Time one whole process (``extra``: more environment variables); raises if it fails."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd, env={**env(), **(extra or {})}, cwd=REPO, stdout=subprocess.DEVNULL
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed")
    return Timing(wall, usage.ru_utime + usage.ru_stime)


def median(timings: list[Timing]) -> Timing:
    return Timing(*(statistics.median(t[i] for t in timings) for i in range(2)))


def ident_cmd(log: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "ident.cli", "identify", str(log), "--robot", "panda",
            "--out", str(out), "--quiet"]  # fmt: skip


def plain_cmd(log: Path, out: Path) -> list[str]:
    return [sys.executable, str(PLAIN), str(log), "--urdf", str(URDF), "--out", str(out)]


def agreement(ident_json: Path, plain_json: Path) -> tuple[float, float, float]:
    """Relative distances (2-norm) ident-plain, ident-truth, plain-truth in plain's basis.

    Both are base parameters ``beta = K pi`` of the same identifiable space: ident's maps
    onto plain's by ``T = K_plain K_ident^+``.
    """
    e, p = json.loads(ident_json.read_text()), json.loads(plain_json.read_text())
    k_ident, k_plain = np.asarray(e["base_matrix"]), np.asarray(p["matrix"])
    t = k_plain @ np.linalg.pinv(k_ident)
    if not np.allclose(t @ k_ident, k_plain, atol=1e-8):
        raise RuntimeError("ident's and the plain pipeline's base parameters span different spaces")
    ours, plain, truth = t @ np.asarray(e["values"]), np.asarray(p["values"]), p["true_values"]

    def rel(a, b):
        return float(np.linalg.norm(np.subtract(a, b)) / np.linalg.norm(b))

    return rel(ours, plain), rel(ours, truth), rel(plain, truth)


def same_estimate(a: Path, b: Path) -> bool:
    """Whether two estimate files have the same values, std and covariance, bit for bit."""
    ea, eb = json.loads(a.read_text()), json.loads(b.read_text())
    return all(ea[k] == eb[k] for k in ("values", "std", "covariance"))


def time_pairs(paths: dict[str, Path], folder: Path, repeat: int) -> dict:
    out = {}
    for fmt, log in paths.items():
        cmds = {
            "ident": ident_cmd(log, folder / f"ident_{fmt}.json"),
            "jit": ident_cmd(log, folder / f"jit_{fmt}.json"),
            "plain": plain_cmd(log, folder / f"plain_{fmt}.json"),
        }
        extra = {"jit": JIT}
        first = {name: run(cmd, extra.get(name)) for name, cmd in cmds.items()}  # warm-up
        times: dict[str, list[Timing]] = {name: [] for name in cmds}
        for r in range(repeat):
            for name in list(cmds) if r % 2 == 0 else list(cmds)[::-1]:
                times[name].append(run(cmds[name], extra.get(name)))
        out[fmt] = {
            "first": first,
            "median": {name: median(ts) for name, ts in times.items()},
            "range": {
                name: (min(t.wall for t in ts), max(t.wall for t in ts))
                for name, ts in times.items()
            },
            "agree": agreement(folder / f"ident_{fmt}.json", folder / f"plain_{fmt}.json"),
            "jit_same": same_estimate(folder / f"ident_{fmt}.json", folder / f"jit_{fmt}.json"),
        }
    return out


def imported_modules(args: list[str]) -> set[str]:
    """Every module a fresh ``python -X importtime ARGS`` process imports."""
    proc = subprocess.run([sys.executable, "-X", "importtime", *args], env=env(), cwd=REPO,
                          capture_output=True, text=True, check=True)  # fmt: skip
    names = re.findall(r"^import time:\s+\d+ \|\s+\d+ \|\s*(\S+)", proc.stderr, flags=re.M)
    return set(names)


def import_times(repeat: int) -> dict[str, Timing]:
    """Median times of ``import X`` in a fresh process minus the bare interpreter's, s."""
    cases = ("", *MODULES)
    times: dict[str, list[Timing]] = {m: [] for m in cases}
    for _ in range(repeat):
        for m in cases:  # interleaved: drift of the machine's load hits every module alike
            times[m].append(run([sys.executable, "-c", f"import {m}" if m else "pass"]))
    bare = median(times[""])
    out = {"": bare}
    for m in MODULES:
        t = median(times[m])
        out[m] = Timing(max(t.wall - bare.wall, 0.0), max(t.cpu - bare.cpu, 0.0))  # noise: >= 0
    return out


def machine() -> str:
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        model = re.search(r"^Model name:\s*(.+)$", lscpu, flags=re.M).group(1).strip()
    except (OSError, AttributeError):
        model = platform.processor() or platform.machine()
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def versions() -> str:
    from importlib.metadata import version

    names = ("numpy", "scipy", "numba", "pin", "pandas", "cvxpy", "matplotlib", "mcap")
    return ", ".join(f"{n} {version(n)}" for n in names)


def table(
    timing: dict, compiled: Timing, helps: list[Timing], imports: dict[str, Timing], pulled: dict
) -> str:
    lines = [
        "| case | ident wall | ident CPU | anchor wall | anchor CPU | ratio (wall) | ratio (CPU) "
        "| note |",
        "|---|---:|---:|---|---:|---:|---:|---|",
    ]
    for fmt, r in timing.items():
        ours, plain = r["median"]["ident"], r["median"]["plain"]
        lo, hi = r["range"]["ident"]
        d_plain, d_ours, d_pl_truth = r["agree"]
        lines.append(
            f"| `ident identify` whole process, {fmt.upper()} | {ours.wall:.2f} s | "
            f"{ours.cpu:.2f} s | {plain.wall:.2f} s (plain pipeline, whole process) | "
            f"{plain.cpu:.2f} s | {plain.wall / ours.wall:.2f}x | {plain.cpu / ours.cpu:.2f}x | "
            f"ident wall {lo:.2f}-{hi:.2f} s, first run {r['first']['ident'].wall:.2f} s; "
            f"estimates differ by {d_plain:.1e} (vs truth: ident {d_ours:.1e}, plain "
            f"{d_pl_truth:.1e}) |"
        )
        jit = r["median"]["jit"]
        same = "bit for bit" if r["jit_same"] else "NOT bit for bit"
        lines.append(
            f"| the same, numba JIT kernels (`IDENT_NO_AOT=1`), {fmt.upper()} | {jit.wall:.2f} s | "
            f"{jit.cpu:.2f} s | {plain.wall:.2f} s | {plain.cpu:.2f} s | "
            f"{plain.wall / jit.wall:.2f}x | {plain.cpu / jit.cpu:.2f}x | first run "
            f"{r['first']['jit'].wall:.2f} s; estimate equal to the ahead-of-time one {same} |"
        )
    lines.append(
        f"| `ident compile` (once: `make setup`) | {compiled.wall:.2f} s | {compiled.cpu:.2f} s "
        "| | | | | the ahead-of-time kernels into the cache, numba's cache warm |"
    )
    h = median(helps)
    lines.append(
        f"| `ident --help` whole process | {h.wall:.2f} s | {h.cpu:.2f} s | 0.5 s (target) | | "
        f"{0.5 / h.wall:.2f}x | | wall {min(t.wall for t in helps):.2f}-"
        f"{max(t.wall for t in helps):.2f} s |"
    )
    for m in MODULES:
        where = [name for name, mods in pulled.items() if m in mods]
        lines.append(
            f"| `import {m}` alone | {imports[m].wall:.2f} s | {imports[m].cpu:.2f} s | | | | | "
            f"imported by: {', '.join(where) or 'none of these'} |"
        )
    return "\n".join(lines)


def notes(repeat: int, bare: Timing) -> str:
    return (
        f"Medians of {repeat} whole processes each (runs alternated, after one warm-up run "
        'each: "first run" includes loading the compiled kernels (the ahead-of-time extension, '
        "or numba's cache) and filling the user's cache of parsed URDFs and base parameters). "
        "Ratio = anchor / ident (> 1: ident "
        "is faster; for `--help`, target / ident). On a loaded machine the CPU ratio is the "
        "steadier one; on an idle one, wall is about CPU for these single-threaded start-ups. "
        "The plain pipeline "
        "is `benchmarks/plain_pipeline.py` (pandas or mcap + mcap_ros2, scipy `sosfiltfilt` "
        "on every signal, a per-sample Pinocchio regressor loop, pivoted QR, lstsq); the "
        "estimates are compared as relative 2-norm distances in the plain pipeline's base "
        "parameters (ident's mapped by `K_plain K_ident^+`) and against the simulated robot's "
        'own. Import times: `python -c "import X"` minus the bare interpreter '
        f"({bare.wall:.3f} s wall, {bare.cpu:.3f} s CPU), each in a fresh process; "
        '"imported by" from `python -X importtime`. CPU = user + system time of the process, '
        "all threads.\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="update benchmarks/README.md")
    parser.add_argument("--quick", action="store_true", help="5 s log, 2 repeats (not for README)")
    parser.add_argument("--repeat", type=int, default=None, help="repeats per case (default 5)")
    args = parser.parse_args()
    repeat = args.repeat or (2 if args.quick else 5)
    duration = 5.0 if args.quick else 20.0
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="ident-startup-") as tmp:
        folder = Path(tmp)
        paths = make_logs(folder, duration)
        # the timed processes keep their parsed URDF and base parameters here (filled by the
        # warm-up run, as a user's first run fills ~/.cache/ident), not in the user's cache
        os.environ["IDENT_CACHE_DIR"] = str(folder / "cache")
        compiled = run(
            [sys.executable, "-m", "ident.cli", "compile", "--quiet", "--only", "identify"]
        )
        timing = time_pairs(paths, folder, repeat)
        helps = [run([sys.executable, "-m", "ident.cli", "--help"]) for _ in range(repeat)]
        imports = import_times(repeat)
        pulled = {
            "`ident --help`": imported_modules(["-m", "ident.cli", "--help"]),
            "`identify` MCAP": imported_modules(ident_cmd(paths["mcap"], folder / "x.json")[1:]),
            "`identify` CSV": imported_modules(ident_cmd(paths["csv"], folder / "x.json")[1:]),
        }
    text = (
        f"`benchmarks/startup.py`{' (quick run)' if args.quick else ''}: a {duration:g} s, "
        f"7-DOF (Panda), 1 kHz simulated log without accelerations, as MCAP and CSV.\n\n"
        f"Machine: {machine()}; load average {load_start:.1f} at the start, "
        f"{os.getloadavg()[0]:.1f} at the end; {versions()}.\n\n"
        + table(timing, compiled, helps, imports, pulled)
        + "\n\n"
        + notes(repeat, imports[""])
    )
    print(text)
    if args.write:
        write_section(text)


def write_section(text: str) -> None:
    content = README.read_text() if README.exists() else "# Benchmarks\n"
    section = "## startup\n\n" + text + "\n"
    if re.search(r"^## startup\n", content, flags=re.M):
        content = re.sub(r"^## startup\n.*?(?=^## |\Z)", lambda _: section, content,
                         flags=re.M | re.S)  # fmt: skip
    else:
        content = content.rstrip("\n") + "\n\n" + section
    README.write_text(content)


if __name__ == "__main__":
    sys.exit(main())
