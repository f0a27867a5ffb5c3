"""Real-time factor of the closed-loop simulator.

Rows: the paper's 12 s experiments at 1 kHz (VI-A: PD+ with the online estimator; VI-B:
composite adaptive), and a 7-DOF (Panda) Fourier-excitation run with the online estimator.
Anchors, in the same run: scipy's DOP853 at rtol 1e-10 driving the same compiled right-hand
side (the accuracy reference), and the issue's plain-Python reference (3-5 s for VI-A,
i.e. ~3x real time; the target is >= 20x). Wall time is the best of ``--repeat`` runs;
CPU time of the thread is shown too because the machine is shared.

Run: ``.venv/bin/python benchmarks/simulate.py [--repeat 3]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ident.robot import load_robot
from ident.simulate.experiments import excitation_run, paper_vi_a, paper_vi_b

PLAIN_PYTHON_S = 4.0  # the plain-Python reference for VI-A: 3-5 s


def panda_excitation(duration: float = 10.0, **kwargs):
    """The 7-DOF run: Panda, PD+ with the online estimator along an optimized excitation."""
    return excitation_run(
        load_robot("panda"), duration=duration, period=5.0, candidates=4, **kwargs
    )


def timed(make, repeat: int):
    make()  # compile / warm the caches
    best_wall, best_cpu, res = np.inf, np.inf, None
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.thread_time()
        res = make()
        best_wall = min(best_wall, time.perf_counter() - wall)
        best_cpu = min(best_cpu, time.thread_time() - cpu)
    return best_wall, best_cpu, res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rows = []
    cases = [
        ("VI-A PD+ online estimator, planar 3R, 12 s @ 1 kHz", lambda **k: paper_vi_a(**k)),
        ("VI-B composite adaptive, planar 3R, 12 s @ 1 kHz", lambda **k: paper_vi_b(**k)),
        ("Fourier excitation, Panda 7-DOF, 10 s @ 1 kHz", lambda **k: panda_excitation(**k)),
    ]
    for name, make in cases:
        wall, cpu, res = timed(make, args.repeat)
        ref_wall, _, ref = timed(lambda make=make: make(method="dop853"), 1)
        duration = res.time[-1]
        dev = float(
            np.max(
                np.abs(res.estimates[-1] - ref.estimates[-1])
                / np.maximum(np.abs(ref.estimates[-1]), 1e-12)
            )
        )
        rows.append(
            (
                name,
                duration,
                wall,
                cpu,
                duration / wall,
                res.substeps,
                ref_wall,
                ref_wall / wall,
                dev,
            )
        )
    print(
        "| run | sim s | wall s | CPU s | x real time | RK4 steps | DOP853 s | speed-up vs "
        "DOP853 | max rel. diff vs DOP853 |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r[0]} | {r[1]:.0f} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.1f} | {r[5]} | "
            f"{r[6]:.2f} | {r[7]:.1f} | {r[8]:.1e} |"
        )
    a = rows[0]
    print()
    print(
        f"VI-A vs the issue's plain-Python reference ({PLAIN_PYTHON_S:.0f} s, ~3x real time): "
        f"{PLAIN_PYTHON_S / a[2]:.1f}x faster; target >= 20x real time: "
        f"{'met' if a[4] >= 20 else 'NOT met'} ({a[4]:.1f}x)."
    )


if __name__ == "__main__":
    main()
