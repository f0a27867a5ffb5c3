"""Benchmark of the torque model's defaults as a user meets them: whole processes, with the
model selection, against ``--select none`` and the plain least-squares script, in one run.

1. Simulates two 20 s, 1 kHz logs of the bundled Panda (the training and the held-out one,
   two seeds of ``ident.trajectory.fourier_excitation``) with viscous, ``tanh`` Coulomb
   (0.05 rad/s) and offset friction per joint and white torque noise (0.05 N·m), no
   accelerations, as CSV files with the columns ``t, q_<joint>, dq_<joint>, tau_<joint>``.
2. Times whole processes, alternated, medians of ``--repeats``: ``ident identify train.csv
   --robot panda --model torque`` (the defaults: cross-validation over 168 candidates and the
   block jackknife), the same with ``--select none``, and the plain least-squares script with
   friction and armature (``shared/realdata/tools/real_torque_anchor.py``: pandas, scipy,
   a per-sample Pinocchio regressor loop; it fits the training log and predicts the held-out
   one in the same process).
3. Scores each on the held-out log (``ident predict``; the script's own prediction) with
   ``shared/realdata/tools/score_torque.py``: held-out NRMSE per joint, %.

Needs the team's ``shared/realdata/tools`` (``$IDENT_SHARED``) for the anchor and the scorer.
Prints a markdown table; ``--write`` replaces the ``## selection`` section of
``benchmarks/README.md``. Run: ``.venv/bin/python benchmarks/selection.py [--write]``.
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

import numpy as np
import pandas as pd

from ident.dynamics import inverse_dynamics
from ident.robot import load_robot
from ident.trajectory import fourier_excitation

README = Path(__file__).resolve().parent / "README.md"
REPO = Path(__file__).resolve().parents[1]


def shared_tools() -> Path:
    root = Path(os.environ.get("IDENT_SHARED", REPO.parent / "shared"))
    return root / "realdata" / "tools"


def write_log(robot, path: Path, seed: int, duration: float = 20.0) -> None:
    """A simulated torque log with friction and noise, in the scorer's column names."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1e-3)
    n = robot.n_joints
    excitation = fourier_excitation(n, period=5.0, duration=duration, seed=seed,
                                    position_limits=robot.position_limits,
                                    velocity_limits=robot.velocity_limits)  # fmt: skip
    q, dq, ddq = excitation.evaluate(t)
    tau = inverse_dynamics(robot, robot.nominal, q, dq, ddq)
    friction = np.random.default_rng(7).uniform(0.1, 0.5, (3, n))
    tau = tau + friction[0] * dq + friction[1] * np.tanh(dq / 0.05) + friction[2]
    tau = tau + 0.05 * rng.normal(size=tau.shape)
    columns = {"t": t}
    for j, name in enumerate(robot.joint_names):
        columns |= {f"q_{name}": q[:, j], f"dq_{name}": dq[:, j], f"tau_{name}": tau[:, j]}
    pd.DataFrame(columns).to_csv(path, index=False)


def timed(cmd: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=REPO)
    return time.perf_counter() - start


def score(tools: Path, measured: Path, predicted: Path) -> list[float]:
    out = subprocess.run([sys.executable, str(tools / "score_torque.py"), str(measured),
                          str(predicted)], check=True, capture_output=True, text=True)  # fmt: skip
    return json.loads(out.stdout)["nrmse_percent"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    tools = shared_tools()
    if not (tools / "real_torque_anchor.py").exists():
        raise SystemExit(f"needs {tools}/real_torque_anchor.py (set IDENT_SHARED)")
    robot = load_robot("panda")
    urdf = str(REPO / "datasets" / "robots" / "panda.urdf")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        train, valid = work / "train.csv", work / "valid.csv"
        write_log(robot, train, seed=1)
        write_log(robot, valid, seed=2)
        ident = [sys.executable, "-m", "ident.cli"]
        runs = {
            "ident identify, defaults (--select cv)": [*ident, "identify", str(train), "--robot",
                                                       "panda", "--model", "torque", "--out",
                                                       str(work / "cv.json"), "--quiet"],
            "ident identify --select none": [*ident, "identify", str(train), "--robot", "panda",
                                             "--model", "torque", "--select", "none", "--out",
                                             str(work / "none.json"), "--quiet"],
            "plain least squares with friction (fit + predict)": [
                sys.executable, str(tools / "real_torque_anchor.py"), urdf, str(train),
                str(valid), str(work / "anchor.csv")],
        }  # fmt: skip
        cv_run, none_run, anchor_run = runs
        times: dict[str, list[float]] = {k: [] for k in runs}
        for r in range(args.repeats):
            order = list(runs) if r % 2 == 0 else list(reversed(runs))
            for name in order:
                times[name].append(timed(runs[name]))
        scores = {}
        for tag, name in (("cv", cv_run), ("none", none_run)):
            pred = work / f"{tag}.csv"
            subprocess.run([*ident, "predict", str(work / f"{tag}.json"), str(valid), "--robot",
                            "panda", "--out", str(pred)], check=True, capture_output=True,
                           cwd=REPO)  # fmt: skip
            scores[name] = score(tools, valid, pred)
        scores[anchor_run] = score(tools, valid, work / "anchor.csv")
        chosen = json.loads((work / "cv.json").read_text())["diagnostics"]["selection"]
        pick = chosen["candidates"][chosen["chosen"]]
    anchor = statistics.median(times[anchor_run])
    lines = [
        f"`benchmarks/selection.py` on {platform.machine()}, {os.cpu_count()} cores, load "
        f"{os.getloadavg()[0]:.1f}, medians of {args.repeats} alternated runs; simulated Panda "
        "torque logs (20 s at 1 kHz, viscous + tanh(dq/0.05) Coulomb + offset friction, "
        "0.05 N·m noise), held-out NRMSE on a second log:",
        "",
        "| whole process | wall, s | vs the plain script | held-out NRMSE per joint, % |",
        "|---|---:|---:|---|",
    ]
    for name in runs:
        wall = statistics.median(times[name])
        per = ", ".join(f"{v:.2f}" for v in scores[name])
        lines.append(f"| {name} | {wall:.2f} | {anchor / wall:.2f}x | {per} |")
    lines += [
        "",
        f"The selection chose `{pick['filter']} {pick['friction']}"
        f"{' +armature' if pick['armature'] else ''}` (the data's friction is tanh 0.05).",
    ]
    text = "\n".join(lines)
    print(text)
    if args.write:
        body = README.read_text()
        section = f"## selection\n\n{text}\n"
        if "## selection" in body:
            body = re.sub(r"## selection\n.*?(?=\n## |\Z)", section, body, flags=re.S)
        else:
            body = body.rstrip("\n") + "\n\n" + section
        README.write_text(body)


if __name__ == "__main__":
    main()
