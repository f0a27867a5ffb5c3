"""Regenerates the tables of docs/workflows.md: ``.venv/bin/python docs/workflows_example.py``.

Every run is a closed-loop simulation (:func:`ident.simulate.core.simulate`, computed-torque
control on a Fourier excitation) seen through noisy sensors (F/T 0.5 N and 0.02 N·m std,
18-bit encoders), identified with :func:`ident.estimation.identify`.
"""

from __future__ import annotations

import numpy as np

from ident.baseparams import base_parameters
from ident.control import ComputedTorque, Parameterization
from ident.identification import RowSpec, identify
from ident.robot import load_robot, planar3
from ident.simulate.core import SimulationConfig, simulate
from ident.simulate.plant import Plant
from ident.simulate.sensors import SensorModel
from ident.trajectory import fourier_excitation

ENCODER = 2 * np.pi / 2**18


def run(plant, duration=30.0, seed=1):
    robot = plant.robot
    bp = base_parameters(robot, known=robot.known)
    param = Parameterization.from_base(bp)
    traj = fourier_excitation(robot.n_joints, period=10.0, harmonics=5, duration=duration,
                              position_limits=robot.position_limits, seed=seed)  # fmt: skip
    k = len(robot.sensor.axes)
    noise = [0.5 if a.startswith("f") else 0.02 for a in robot.sensor.axes][:k]
    sensors = SensorModel(wrench_noise=noise, encoder_resolution=ENCODER, seed=seed)
    res = simulate(
        plant,
        ComputedTorque(kp=100.0, kd=20.0),
        traj,
        param,
        theta0=bp.values(plant.pi),
        config=SimulationConfig(rate=1000.0, sensors=sensors),
    )
    return res.log


def table(rows, header):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def friction() -> str:
    robot = planar3()
    plant = Plant(robot, viscous=[0.5, 0.3, 0.2], coulomb=[0.3, 0.2, 0.1], torque_constant=0.9)
    log = run(plant)
    wrench = identify([log], robot, method="wls", spec=RowSpec(form="filtered"),
                      true_params=robot.nominal)  # fmt: skip
    torque = identify([log], robot, method="wls", spec=RowSpec(form="accel", model="torque"),
                      true_params=robot.nominal)  # fmt: skip
    rows = []
    for j, name in enumerate(wrench.expressions):
        true = wrench.true_values[j]
        e_w = 100 * (wrench.values[j] - true) / true
        t_idx = list(torque.expressions).index(name) if name in torque.expressions else None
        e_t = (f"{100 * (torque.values[t_idx] - true) / true:+.2f} %"
               if t_idx is not None else "not in the torque model")  # fmt: skip
        rows.append((f"`{name}`", f"{true:.4g}", f"{wrench.values[j]:.4g}", f"{e_w:+.2f} %", e_t))
    return table(rows, ["base parameter", "true", "from base wrench", "error", "from torques"])


def payload() -> str:
    robot = load_robot("panda")
    pi = robot.nominal.copy()
    load = np.array([1.5, 0.03, -0.015, 0.12, 0.02, 0.001, 0.025, -0.002, 0.0015, 0.012])
    pi[-10:] += load
    log = run(Plant(robot, pi=pi), duration=20.0)
    known = dict(zip(robot.param_names[:-10], map(float, pi[:-10]), strict=True))
    est = identify([log], robot, method="wls", spec=RowSpec(form="filtered"), known=known,
                   true_params=pi)  # fmt: skip
    rows = [(f"`{e}`", f"{t:.5g}", f"{v:.5g}", f"{s:.2g}", f"{100 * abs(v - t) / abs(t):.2f} %")
            for e, t, v, s in zip(est.expressions, est.true_values, est.values, est.std,
                                  strict=True)]  # fmt: skip
    return table(rows, ["payload parameter (link 7)", "true", "estimate", "std", "error"])


def combined() -> str:
    robot = planar3()
    log = run(Plant(robot), duration=20.0)
    # the simulator logs the commanded torque exactly: give the torque sensors 0.05 N·m noise
    rng = np.random.default_rng(7)
    log = log.replace(tau=log.tau + 0.05 * rng.normal(size=log.tau.shape))
    rows = []
    for label, spec in [("base wrench", RowSpec(form="accel")),
                        ("joint torques", RowSpec(form="accel", model="torque")),
                        ("combined (WLS)", RowSpec(form="accel", model="combined"))]:  # fmt: skip
        est = identify([log], robot, method="wls", spec=spec, true_params=robot.nominal)
        rel = 100 * est.std / np.abs(est.values)
        rows.append((label, str(est.values.size), f"{rel.max():.3f} %", f"{np.median(rel):.3f} %",
                     f"{est.diagnostics['condition_number']:.3g}"))  # fmt: skip
    return table(rows, ["rows", "base parameters", "max rel. std", "median rel. std",
                        "condition number"])  # fmt: skip


if __name__ == "__main__":
    import sys

    chosen = sys.argv[1:] or ["friction", "payload", "combined"]
    for title, fn in [("friction", friction), ("payload", payload), ("combined", combined)]:
        if title not in chosen:
            continue
        print(f"### {title}\n\n{fn()}\n", flush=True)
