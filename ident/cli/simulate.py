"""``ident simulate`` and ``ident reproduce-paper``: closed-loop runs, logs, the paper's figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from ident.cli.app import app
from ident.errors import InputError

EXPERIMENTS = ("pdplus-online", "composite", "excitation")
console = Console(stderr=True)


def _floats(text: str | None, what: str) -> list[float]:
    if not text:
        return []
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{what} must be comma-separated numbers, got {text!r}") from None


def _noise(text: str | None):
    """``wrench=STD[,STD..];encoder=RES;velocity=differentiated|measured;bias=B[,..]``."""
    from ident.simulate import SensorModel

    if not text:
        return SensorModel()
    opts: dict = {}
    for part in text.split(";"):
        if not part.strip():
            continue
        key, sep, value = part.partition("=")
        key = key.strip()
        if not sep:
            raise InputError(f"--noise item {part!r}: expected KEY=VALUE")
        if key == "wrench":
            vals = _floats(value, "--noise wrench")
            opts["wrench_noise"] = vals[0] if len(vals) == 1 else vals
        elif key == "bias":
            vals = _floats(value, "--noise bias")
            opts["wrench_bias"] = vals[0] if len(vals) == 1 else vals
        elif key == "encoder":
            opts["encoder_resolution"] = _floats(value, "--noise encoder")[0]
        elif key == "velocity":
            opts["velocity"] = value.strip()
        elif key == "seed":
            opts["seed"] = int(value)
        else:
            raise InputError(
                f"--noise key {key!r} unknown; expected wrench, bias, encoder, velocity, seed"
            )
    return SensorModel(**opts)


def _friction(text: str | None) -> dict:
    """``viscous=FV;coulomb=FC;kt=RATIO`` (scalars or per-joint comma lists)."""
    if not text:
        return {}
    out: dict = {}
    names = {"viscous": "viscous", "coulomb": "coulomb", "kt": "torque_constant"}
    for part in text.split(";"):
        if not part.strip():
            continue
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in names:
            raise InputError(f"--friction item {part!r}: expected viscous=, coulomb= or kt=")
        vals = _floats(value, f"--friction {key}")
        out[names[key.strip()]] = vals[0] if len(vals) == 1 else vals
    return out


@app.command("simulate")
def simulate_command(
    robot: str = typer.Option("planar3", help="planar3, a bundled URDF name, or a .urdf path."),
    experiment: str = typer.Option("pdplus-online", help="pdplus-online | composite | excitation"),
    out: Path = typer.Option(..., readable=False, help="Log to write: run.csv or run.mcap."),
    duration: float = typer.Option(None, help="Seconds (default: 12 s, the paper's maneuver)."),
    rate: float = typer.Option(1000.0, help="Sensor/log rate, Hz."),
    noise: str = typer.Option(
        None, help="e.g. 'wrench=0.05;bias=0.1;encoder=1e-4;velocity=differentiated'."
    ),
    friction: str = typer.Option(None, help="e.g. 'viscous=0.1;coulomb=0.2;kt=0.95'."),
    seed: int = typer.Option(0, help="Seed of the Fourier excitation."),
    joint_rate: float = typer.Option(None, help="Encoder rate, Hz (default --rate)."),
    wrench_rate: float = typer.Option(None, help="Force/torque sensor rate, Hz (default --rate)."),
) -> None:
    """Simulate a closed-loop run and write what the sensors saw (ideal unless --noise).

    With different joint and wrench rates a .mcap gets one topic per sensor at its own rate;
    a .csv gets the joint stamps with the latest wrench sample held.
    """
    from ident.baseparams import base_parameters
    from ident.control import CompositeAdaptive, Parameterization, PDPlus
    from ident.ingest.dispatch import write_log
    from ident.robot import load_robot
    from ident.simulate import GradientEstimator, Plant, simulate
    from ident.simulate.experiments import VI_A_GAINS, VI_B_GAINS
    from ident.trajectory import paper_maneuver

    if experiment not in EXPERIMENTS:
        raise InputError(f"--experiment must be one of {EXPERIMENTS}, got {experiment!r}")
    if duration is not None and not duration > 0:
        raise InputError(f"--duration must be > 0 s, got {duration}")
    rob = load_robot(robot)
    plant = Plant(rob, **_friction(friction))
    sensors = _noise(noise)
    if joint_rate is not None or wrench_rate is not None:
        import dataclasses

        sensors = dataclasses.replace(sensors, joint_rate=joint_rate, wrench_rate=wrench_rate)
    paper = rob.name == "planar3"
    n = rob.n_joints
    length = duration or 12.0
    if experiment == "excitation" or not paper:
        from ident.simulate.experiments import optimized_excitation, urdf_defaults

        gain = VI_A_GAINS["gamma_inv"] if paper else 0.05
        traj, _ = optimized_excitation(rob, period=4.0, duration=length, seed=seed, gain=gain)
    else:
        traj = paper_maneuver(n, repeats=max(1, math.ceil(length / 6.0)))
    extra = {} if paper else urdf_defaults(rob, traj)
    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        bar.add_task(f"simulating {experiment} on {rob.name} ({length:g} s)", total=None)
        theta0 = extra.get("theta0")
        if experiment == "composite":
            base = base_parameters(rob)
            known = [base.n_base - 1] if paper else []
            param = Parameterization.from_base(base, known=known)
            p = VI_B_GAINS["p"] if paper else 0.05
            kd = VI_B_GAINS["kd"] if paper else extra["kd"]
            ctrl = CompositeAdaptive(kd=kd, lam=VI_B_GAINS["lam"], p=p, r=1.0)
            result = simulate(
                plant, ctrl, traj, param, duration=length, rate=rate, sensors=sensors, theta0=theta0
            )
        else:
            param = Parameterization.from_base(base_parameters(rob))
            gain = VI_A_GAINS["gamma_inv"] if paper else extra["gain"]
            kp, kd = (VI_A_GAINS["kp"], VI_A_GAINS["kd"]) if paper else (extra["kp"], extra["kd"])
            result = simulate(
                plant,
                PDPlus(kp=kp, kd=kd),
                traj,
                param,
                estimator=GradientEstimator(gain=gain),
                duration=length,
                rate=rate,
                sensors=sensors,
                theta0=theta0,
            )
        if (
            out.suffix.lower() == ".mcap"
            and (sensors.joint_rate or sensors.wrench_rate)
            and ((sensors.joint_rate or rate) != (sensors.wrench_rate or rate))
        ):
            from ident.ingest.mcap.write import write_mcap_streams
            from ident.simulate.sensors import sense_streams

            joints, wrench = sense_streams(result, rob, sensors, rate=rate)
            write_mcap_streams(out, joints, wrench)
        else:
            write_log(result.log, out)
    true = result.true_values
    scale = float(np.linalg.norm(true)) or 1.0
    start = np.linalg.norm(result.estimates[0] - true) / scale
    end = np.linalg.norm(result.estimates[-1] - true) / scale
    typer.echo(
        f"wrote {out} ({result.log.n_samples} samples, {length:g} s, "
        f"{result.info['wall_s']:.2f} s wall); estimate error |theta - theta*| / |theta*|: "
        f"{100 * start:.3g} % at the start, {100 * end:.3g} % at the end"
    )


@app.command("reproduce-paper")
def reproduce_paper(
    out: Path = typer.Option(
        ..., readable=False, help="Folder for fig2.png .. fig6.png and summary.json."
    ),
    excitation: bool = typer.Option(True, help="Also run the Fourier-excitation comparison."),
) -> None:
    """Both experiments of the paper's Section VI with its gains: figures and summary.json."""
    from ident.report.simulation import estimates_figure, paper_figures
    from ident.simulate.experiments import excitation_run, paper_vi_a, paper_vi_b, summary

    out.mkdir(parents=True, exist_ok=True)
    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task("VI-A: PD+ with online estimation", total=None)
        vi_a = paper_vi_a(safety=0.5)
        bar.update(task, description="VI-B: composite adaptive")
        vi_b = paper_vi_b(safety=0.5)
        exc = None
        if excitation:
            bar.update(task, description="Fourier excitation with the VI-A gains")
            exc = excitation_run(safety=0.5)
        bar.update(task, description="figures")
        paths = paper_figures(vi_a, vi_b, out)
        if exc is not None:
            paths.append(
                estimates_figure(
                    exc,
                    out / "excitation_estimates.png",
                    "Fourier excitation (PD+ online): estimates vs actual",
                )
            )
    data = summary(vi_a, vi_b, exc)
    (out / "summary.json").write_text(json.dumps(data, indent=1, default=float))
    a = data["VI_A_pdplus_online"]
    b = data["VI_B_composite"]
    typer.echo(
        f"VI-A max relative error at 12 s: {100 * max(a['relative_error']):.2f} %; "
        f"weakest directions eigenvalues {a['gramian_eigenvalues'][0]:.3g}, "
        f"{a['gramian_eigenvalues'][1]:.3g}"
    )
    typer.echo(f"VI-B max relative error at 12 s: {100 * max(b['relative_error']):.4f} %")
    typer.echo(f"wrote {', '.join(p.name for p in paths)} and summary.json to {out}")
