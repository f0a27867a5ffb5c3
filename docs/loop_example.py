"""Regenerates the static-identification table and the designed-vs-random figure of
docs/workflows.md: ``.venv/bin/python docs/loop_example.py static|design``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ident.excitation import design_excitation
from ident.identification import RowSpec, identify
from ident.robot import load_robot, planar3
from ident.simulate import SensorModel
from ident.simulate.experiments import tracking_run
from ident.simulate.postures import PostureConfig, posture_log

LEVEL = np.array([0.0, 0.0, -9.81])
TILTS = (
    LEVEL,
    np.array([0.0, 9.81 * np.sin(0.3), -9.81 * np.cos(0.3)]),
    np.array([9.81 * np.sin(0.3), 0.0, -9.81 * np.cos(0.3)]),
)
FIGURE = Path(__file__).parent / "figures" / "designed_vs_random.png"


def gravity_row(robot, gravities, noise):
    """Base-parameter count, worst relative error (noise-free), worst |error| / std (noisy)."""
    cells = []
    for wrench_noise in (0.0, noise):
        logs = [
            posture_log(robot, PostureConfig(n_postures=20, hold=0.1, move=0.05, seed=i,
                                             wrench_noise=wrench_noise), gravity=g)
            for i, g in enumerate(gravities)
        ]  # fmt: skip
        try:
            est = identify(logs, robot, method="ols", spec=RowSpec.parse(model="gravity"),
                           log_gravity=gravities, true_params=robot.nominal)  # fmt: skip
        except Exception as exc:  # a level planar3: nothing identifiable
            return f"0 | - | - ({type(exc).__name__})"
        err = est.values - est.true_values
        cells.append(np.max(np.abs(err) / np.abs(est.true_values)) if not wrench_noise
                     else np.max(np.abs(err) / est.std))  # fmt: skip
    return f"{est.values.size} | {cells[0]:.1e} | {cells[1]:.2f}"


def static_table() -> None:
    print("| robot | base | gravity base parameters | max rel. error, noise-free | "
          "max abs(error)/std, 0.05 N / N·m noise |")  # fmt: skip
    print("|---|---|---|---|---|")
    for robot in (planar3(), load_robot("panda")):
        for label, gravities in (("level", [LEVEL]), ("level + 2 tilts of 17 deg", TILTS)):
            print(f"| {robot.name} | {label} | {gravity_row(robot, list(gravities), 0.05)} |")


def design_figure() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panda = load_robot("panda")
    design = design_excitation(panda, "wrench", max_acceleration=6.0, seed=0, duration=4.0,
                               harmonics=4, max_iterations=30, criterion_rate=25.0)  # fmt: skip
    stds = []
    for traj in (design.trajectory, design.initial):
        sensors = SensorModel(wrench_noise=[0.5] * 3 + [0.02] * 3, seed=3)
        run = tracking_run(panda, traj, controller="computed-torque", sensors=sensors)
        est = identify([run.log], panda, method="ols", spec=RowSpec.parse("none"))
        stds.append(est.std)
    ratio = stds[0] / stds[1]
    fig, ax = plt.subplots(figsize=(9, 3.2))
    ax.bar(np.arange(1, ratio.size + 1), ratio)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("base parameter (beta index)")
    ax.set_ylabel("std designed / std random")
    ax.set_title(f"Panda, 4 s, 4 harmonics, same noise: geometric mean "
                 f"{np.exp(np.mean(np.log(ratio))):.2f}, max {ratio.max():.3f}")  # fmt: skip
    fig.tight_layout()
    FIGURE.parent.mkdir(exist_ok=True)
    fig.savefig(FIGURE, dpi=100)
    print(f"condition number {design.before.condition:.3g} -> {design.after.condition:.3g}; "
          f"std ratio geometric mean {np.exp(np.mean(np.log(ratio))):.3f}, median "
          f"{np.median(ratio):.3f}, max {ratio.max():.4f}; wrote {FIGURE.name}")  # fmt: skip


if __name__ == "__main__":
    {"static": static_table, "design": design_figure}[
        sys.argv[1] if len(sys.argv) > 1 else "static"
    ]()
