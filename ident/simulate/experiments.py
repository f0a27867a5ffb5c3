"""The paper's two experiments (Section VI), a Fourier-excitation run, and their diagnostics.

:func:`run_experiment` runs them by the names ``ident simulate --experiment`` takes
(:data:`EXPERIMENTS`). Every runner takes the robot as a :class:`~ident.robot.Robot` or a
:class:`~ident.simulate.plant.Plant` (friction, torque-constant error) and passes ``config``
and any :class:`~ident.simulate.core.SimulationConfig` fields given as keywords (``rate``,
``safety``, ``method``, ``sensors``, ...) on to :func:`~ident.simulate.core.simulate`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from ident.arrays import per_entry
from ident.baseparams import base_parameters
from ident.control import CompositeAdaptive, ComputedTorque, Parameterization, PDPlus
from ident.dynamics import mass_matrix
from ident.errors import InputError
from ident.regressors import base_wrench, sensor_rows
from ident.robot import Robot, planar3
from ident.simulate.core import SimulationConfig, SimulationResult, as_plant, simulate
from ident.simulate.estimator import OnlineGradientLaw, OnlineLeastSquares
from ident.simulate.plant import Plant
from ident.trajectory import fourier_excitation, paper_maneuver

Array = NDArray[np.float64]

VI_A_GAINS = {"gamma_inv": [12.0, 3.0, 10.0, 3.0, 55.0, 15.0], "kp": 10.0, "kd": 5.0}
VI_B_GAINS = {"kd": 10.0, "lam": 5.0, "p": [5.0, 5.0, 20.0, 5.0, 20.0], "r": 1.0}
PAPER_NAMES = ("I3", "cx3", "I2 + m3*l2^2", "cx2 + m3*l2", "I1 + (m2+m3)*l1^2", "cx1 + (m2+m3)*l1")
EXPERIMENTS: tuple[str, ...] = ("pdplus-online", "composite", "excitation", "computed-torque-ls")
TRACKING_CONTROLLERS: tuple[str, ...] = ("pdplus", "computed-torque")
CTM_LS_GAINS = {"kp": 100.0, "kd": 20.0, "p0": 1e4, "prior": 0.5}
"""Computed torque + online least squares: ``Kp`` (1/s²), ``Kd`` (1/s), ``P_0`` (times the
identity) and the initial estimate as a fraction of the true base parameters."""
URDF_ESTIMATOR_GAIN = 0.05  # gradient-law gain (and composite P) for robots other than the paper's


def _config(config: SimulationConfig | None, options: dict) -> SimulationConfig:
    """``config`` (default ``SimulationConfig()``) with the fields in ``options`` replaced."""
    try:
        return dataclasses.replace(config or SimulationConfig(), **options)
    except TypeError as exc:  # an unknown keyword
        raise InputError(f"unknown simulation option: {exc}") from None


def _robot(robot: Robot | Plant | None) -> Robot | Plant:
    return planar3() if robot is None else robot


def paper_vi_a(
    *,
    repeats: int = 2,
    robot: Robot | Plant | None = None,
    trajectory=None,
    config: SimulationConfig | None = None,
    **options,
) -> SimulationResult:
    """Section VI-A: PD+ with the online base-wrench estimator of beta (6), estimates from 0."""
    robot = _robot(robot)
    rob = as_plant(robot).robot
    param = Parameterization.from_base(base_parameters(rob))
    traj = trajectory or paper_maneuver(rob.n_joints, repeats=repeats)
    return simulate(
        robot,
        PDPlus(kp=VI_A_GAINS["kp"], kd=VI_A_GAINS["kd"]),
        traj,
        param,
        estimator=OnlineGradientLaw(gain=VI_A_GAINS["gamma_inv"]),
        config=_config(config, options),
    )


def paper_vi_b(
    *,
    repeats: int = 2,
    sign: str = "corrected",
    prediction: str = "wrench",
    robot: Robot | Plant | None = None,
    r: float | None = None,
    config: SimulationConfig | None = None,
    **options,
) -> SimulationResult:
    """Section VI-B: composite adaptive on alpha (5) with beta6 known, estimates from 0."""
    robot = _robot(robot)
    rob = as_plant(robot).robot
    if prediction == "wrench":
        param = Parameterization.from_base(base_parameters(rob), known=[5])
    else:
        param = Parameterization.from_base(base_parameters(rob, "torque"))
    ctrl = CompositeAdaptive(
        kd=VI_B_GAINS["kd"],
        lam=VI_B_GAINS["lam"],
        p=VI_B_GAINS["p"],
        r=VI_B_GAINS["r"] if r is None else r,
        prediction=prediction,
        sign=sign,
    )
    traj = paper_maneuver(rob.n_joints, repeats=repeats)
    return simulate(robot, ctrl, traj, param, config=_config(config, options))


def ctm_least_squares(
    *,
    repeats: int = 2,
    robot: Robot | Plant | None = None,
    trajectory=None,
    prior: float | None = None,
    p0=None,
    config: SimulationConfig | None = None,
    **options,
) -> SimulationResult:
    """Computed torque fed by the online least-squares law on the base wrench (Ciliz-Narendra).

    The paper's remaining scheme (Section IV-A, its [21]): ``tau = M_hat (ddq_d - Kd de - Kp e)
    + n_hat`` with ``theta`` from :class:`~ident.simulate.estimator.OnlineLeastSquares` on the
    base-wrench error (nothing known). It starts from ``prior`` times the true base parameters
    (:data:`CTM_LS_GAINS`): from 0 the model has no inertia, the arm never moves, the
    horizontal arm's wrench stays 0 and nothing is learned.
    """
    robot = _robot(robot)
    rob = as_plant(robot).robot
    param = Parameterization.from_base(base_parameters(rob))
    traj = trajectory or paper_maneuver(rob.n_joints, repeats=repeats)
    gains = CTM_LS_GAINS
    true = base_parameters(rob).values(as_plant(robot).pi)
    return simulate(
        robot,
        ComputedTorque(kp=gains["kp"], kd=gains["kd"]),
        traj,
        param,
        estimator=OnlineLeastSquares(gain=gains["p0"] if p0 is None else p0),
        theta0=(gains["prior"] if prior is None else prior) * true,
        config=_config(config, options),
    )


def optimized_excitation(
    robot: Robot,
    *,
    period: float = 4.0,
    duration: float = 12.0,
    candidates: int = 16,
    seed: int = 0,
    max_velocity: float = 1.5,
    amplitude: float = 1.0,
    gain=None,
):
    """The best of ``candidates`` random Fourier excitations for the gradient estimator.

    Each candidate is scored by the smallest eigenvalue of ``G^1/2 (sum W^T W dt) G^1/2``
    along one period of its desired motion (base-wrench regressor on the sensor's axes,
    ``G`` the estimator gain, identity by default): the gradient law's slowest convergence
    rate. The largest wins.

    Returns
    -------
    trajectory : FourierTrajectory
    rate : float
        Its slowest rate per period, 1/s.
    """
    base = base_parameters(robot)
    best, best_rate = None, -np.inf
    t = np.linspace(0.0, period, 400, endpoint=False)
    scale = np.sqrt(per_entry(1.0 if gain is None else gain, base.n_base, "gain"))
    for c in range(candidates):
        traj = fourier_excitation(
            robot.n_joints,
            period=period,
            duration=duration,
            seed=seed * 1000 + c,
            position_limits=robot.position_limits,
            velocity_limits=robot.velocity_limits,
            amplitude=amplitude,
            max_velocity=max_velocity,
        )
        q, dq, ddq = traj.evaluate(t)
        w = base.regressor(sensor_rows(robot, base_wrench(robot, q, dq, ddq))) * scale
        w = w.reshape(-1, base.n_base)
        rate = float(np.linalg.eigvalsh(w.T @ w * (t[1] - t[0]))[0])
        if rate > best_rate:
            best, best_rate = traj, rate
    return best, best_rate


def urdf_defaults(robot: Robot, traj) -> dict:
    """Gains and prior for robots other than the paper's arm.

    Bandwidth-scaled PD gains ``Kp = 100 diag(M(q0))``, ``Kd = 20 diag(M(q0))`` (a tiny wrist
    inertia would otherwise make ``Kd / M`` a ~3000 1/s mode), and a prior 20 % off the
    description's values: started at theta = 0 the gradient law on measured accelerations is
    violently unstable on a 7-DOF arm (a positive Jacobian eigenvalue of ~4e5 1/s), which is a
    property of the law, not of the integrator.
    """
    m = np.diag(mass_matrix(robot, robot.nominal, traj.evaluate(np.zeros(1))[0])[0])
    base = base_parameters(robot)
    return {
        "kp": 100.0 * m,
        "kd": 20.0 * m,
        "theta0": 1.2 * base.values(robot.nominal),
        "gain": URDF_ESTIMATOR_GAIN,
    }


def excitation_run(
    robot: Robot | Plant | None = None,
    *,
    duration: float = 12.0,
    period: float = 4.0,
    seed: int = 0,
    candidates: int = 16,
    gain=None,
    kp=None,
    kd=None,
    theta0=None,
    config: SimulationConfig | None = None,
    **options,
) -> SimulationResult:
    """PD+ with the online estimator along a Fourier excitation (different motion per joint).

    The excitation is :func:`optimized_excitation`'s. For the paper's arm the gains default to
    Section VI-A's and the estimates start at 0; for other robots see :func:`urdf_defaults`.
    """
    robot = _robot(robot)
    rob = as_plant(robot).robot
    param = Parameterization.from_base(base_parameters(rob))
    paper = rob.name == "planar3"
    if gain is None:
        gain = VI_A_GAINS["gamma_inv"] if paper else URDF_ESTIMATOR_GAIN
    traj, _ = optimized_excitation(
        rob, period=period, duration=duration, candidates=candidates, seed=seed, gain=gain
    )
    if paper:
        defaults = {"kp": VI_A_GAINS["kp"], "kd": VI_A_GAINS["kd"], "theta0": None}
    else:
        defaults = urdf_defaults(rob, traj)
    return simulate(
        robot,
        PDPlus(kp=defaults["kp"] if kp is None else kp, kd=defaults["kd"] if kd is None else kd),
        traj,
        param,
        theta0=defaults["theta0"] if theta0 is None else theta0,
        estimator=OnlineGradientLaw(gain=gain),
        config=_config(config, {"duration": duration, **options}),
    )


def composite_excitation_run(
    robot: Robot | Plant,
    *,
    duration: float = 12.0,
    period: float = 4.0,
    seed: int = 0,
    candidates: int = 16,
    config: SimulationConfig | None = None,
    **options,
) -> SimulationResult:
    """Composite adaptive (wrench prediction, nothing known) along a Fourier excitation.

    For robots other than the paper's arm: :func:`urdf_defaults`' ``Kd`` and prior, Section
    VI-B's ``Lambda``, ``P = R = ...`` small gains (:data:`URDF_ESTIMATOR_GAIN`, ``R = 1``).
    """
    rob = as_plant(robot).robot
    traj, _ = optimized_excitation(
        rob,
        period=period,
        duration=duration,
        candidates=candidates,
        seed=seed,
        gain=URDF_ESTIMATOR_GAIN,
    )
    defaults = urdf_defaults(rob, traj)
    param = Parameterization.from_base(base_parameters(rob))
    ctrl = CompositeAdaptive(
        kd=defaults["kd"], lam=VI_B_GAINS["lam"], p=URDF_ESTIMATOR_GAIN, r=VI_B_GAINS["r"]
    )
    return simulate(
        robot,
        ctrl,
        traj,
        param,
        theta0=defaults["theta0"],
        config=_config(config, {"duration": duration, **options}),
    )


def run_experiment(
    name: str,
    robot: Robot | Plant | None = None,
    *,
    duration: float = 12.0,
    seed: int = 0,
    config: SimulationConfig | None = None,
    **options,
) -> SimulationResult:
    """One of :data:`EXPERIMENTS` on a robot, as ``ident simulate`` runs it.

    On the paper's arm ``"pdplus-online"`` is Section VI-A and ``"composite"`` Section VI-B
    along the paper's maneuver (repeated to cover ``duration``); ``"excitation"``, and every
    experiment on another robot, runs along an optimized Fourier excitation of ``seed``.

    Parameters
    ----------
    name : {"pdplus-online", "composite", "excitation", "computed-torque-ls"}
    robot : Robot or Plant, optional
        Default: the paper's arm.
    duration : float
        s.
    seed : int
        Seed of the Fourier excitation.
    config : SimulationConfig, optional
    **options
        :class:`~ident.simulate.core.SimulationConfig` fields (``rate``, ``sensors``, ...).

    Raises
    ------
    InputError
        On an unknown experiment name.
    """
    if name not in EXPERIMENTS:
        raise InputError(f"experiment must be one of {EXPERIMENTS}, got {name!r}")
    robot = _robot(robot)
    paper = as_plant(robot).robot.name == "planar3"
    config = _config(config, {"duration": duration, **options})
    if name == "computed-torque-ls":
        traj = None
        if not paper:
            traj, _ = optimized_excitation(as_plant(robot).robot, duration=duration, seed=seed)
        repeats = max(1, math.ceil(duration / 6.0))
        return ctm_least_squares(robot=robot, trajectory=traj, repeats=repeats, config=config)
    if paper and name != "excitation":
        run = paper_vi_a if name == "pdplus-online" else paper_vi_b
        return run(robot=robot, repeats=max(1, math.ceil(duration / 6.0)), config=config)
    if name == "composite":
        return composite_excitation_run(robot, duration=duration, seed=seed, config=config)
    return excitation_run(robot, duration=duration, seed=seed, config=config)


def tracking_run(
    robot: Robot | Plant,
    trajectory,
    *,
    controller: str = "pdplus",
    kp=None,
    kd=None,
    config: SimulationConfig | None = None,
    **options,
) -> SimulationResult:
    """Track a given trajectory in closed loop with the description's model, no adaptation.

    The controller's model is the robot's true base parameters (all known, never adapted);
    on a :class:`~ident.simulate.plant.Plant` with friction or a torque-constant error, those
    act as unmodelled disturbances the feedback rejects.

    Parameters
    ----------
    robot : Robot or Plant
    trajectory
        Any trajectory of :mod:`ident.trajectory`, e.g. a
        :class:`~ident.trajectory.SampledTrajectory` read from a file.
    controller : {"pdplus", "computed-torque"}
        PD+ with :func:`urdf_defaults`' bandwidth-scaled gains (N·m/rad, N·m·s/rad), or
        computed torque with ``Kp = 100`` 1/s², ``Kd = 20`` 1/s.
    kp, kd : float or array_like, optional
        Override the gains (units of the chosen law).
    config : SimulationConfig, optional
        Default duration: the trajectory's.
    **options
        :class:`~ident.simulate.core.SimulationConfig` fields (``rate``, ``sensors``, ...).

    Raises
    ------
    InputError
        On an unknown controller name (or a trajectory that does not fit the robot).
    """
    if controller not in TRACKING_CONTROLLERS:
        raise InputError(f"controller must be one of {TRACKING_CONTROLLERS}, got {controller!r}")
    rob = as_plant(robot).robot
    if getattr(trajectory, "n_joints", None) != rob.n_joints:
        raise InputError(
            f"trajectory has {getattr(trajectory, 'n_joints', None)} joints, robot "
            f"{rob.name!r} has {rob.n_joints}"
        )
    base = base_parameters(rob)
    param = Parameterization.from_base(base, known=range(base.n_base))
    if controller == "pdplus":
        gains = urdf_defaults(rob, trajectory)
        ctrl = PDPlus(kp=gains["kp"] if kp is None else kp, kd=gains["kd"] if kd is None else kd)
    else:
        ctrl = ComputedTorque(kp=100.0 if kp is None else kp, kd=20.0 if kd is None else kd)
    return simulate(robot, ctrl, trajectory, param, config=_config(config, options))


def leg_rms(result: SimulationResult, values: Array, leg: float = 3.0) -> Array:
    """RMS of ``values`` (N, m) over each ``leg``-second window, shape (n_legs, m)."""
    n_legs = max(1, int(np.floor(result.time[-1] / leg + 1e-9)))
    out = []
    for j in range(n_legs):
        mask = (result.time >= j * leg) & (result.time <= (j + 1) * leg)
        out.append(np.sqrt(np.mean(values[mask] ** 2, axis=0)))
    return np.array(out)


def weak_directions(result: SimulationResult, robot: Robot | None = None, count: int = 2):
    """Smallest eigenvalues of ``int W_2^T W_2 dt`` along the run and their directions in theta.

    Returns
    -------
    eigenvalues : ndarray, shape (b_free,)
        All eigenvalues, ascending (units of wrench² s).
    directions : ndarray, shape (count, b)
        Unit eigenvectors of the ``count`` smallest, in the full theta (zero on known entries).
    """
    robot = robot or planar3()
    param = result.parameterization
    w = sensor_rows(robot, base_wrench(robot, result.q, result.dq, result.ddq)) @ param.matrix
    dt = float(np.median(np.diff(result.time)))
    free = ~param.known
    w2 = w[:, :, free]
    gram = np.einsum("nki,nkj->ij", w2, w2) * dt
    vals, vecs = np.linalg.eigh(gram)
    dirs = np.zeros((count, param.n))
    for j in range(count):
        v = vecs[:, j]
        v = v * np.sign(v[np.argmax(np.abs(v))])
        dirs[j, free] = v
    return vals, dirs


def convergence_time(result: SimulationResult, tolerance: float = 0.01) -> Array:
    """First time after which each relative error stays below ``tolerance``, s (inf if never)."""
    true = result.true_values
    rel = np.abs(result.estimates - true) / np.where(np.abs(true) > 0, np.abs(true), 1.0)
    out = np.full(rel.shape[1], np.inf)
    for j in range(rel.shape[1]):
        above = np.flatnonzero(rel[:, j] >= tolerance)
        if above.size == 0:
            out[j] = 0.0
        elif above[-1] < rel.shape[0] - 1:
            out[j] = float(result.time[above[-1] + 1])
    return out


def summary(
    vi_a: SimulationResult,
    vi_b: SimulationResult,
    excitation: SimulationResult | None = None,
    ctm_ls: SimulationResult | None = None,
) -> dict:
    """The JSON-ready summary of ``ident reproduce-paper``."""

    def block(res: SimulationResult) -> dict:
        out = {
            "names": list(res.parameterization.names),
            "paper_names": list(PAPER_NAMES[: res.parameterization.n]),
            "true": res.true_values.tolist(),
            "estimates": {
                f"t={t:g}": res.at(t).tolist() for t in (3.0, 6.0, 12.0) if t <= res.time[-1] + 1e-9
            },
            "final": res.estimates[-1].tolist(),
            "relative_error": res.relative_errors().tolist(),
            "tracking_rms_rad_per_leg": leg_rms(res, res.tracking_error).tolist(),
            "substeps": res.substeps,
            "wall_s": res.info.get("wall_s"),
        }
        if res.prediction_error.shape[1]:
            out["prediction_rms_per_leg"] = leg_rms(res, res.prediction_error).tolist()
        return out

    a = block(vi_a)
    vals, dirs = weak_directions(vi_a)
    a["gramian_eigenvalues"] = vals.tolist()
    a["weakly_excited_directions"] = [
        {
            "eigenvalue": float(vals[j]),
            "direction": dirs[j].tolist(),
            "reading": " ".join(
                f"{c:+.3f}*[{name}]"
                for c, name in zip(dirs[j], PAPER_NAMES, strict=False)
                if abs(c) > 0.05
            ),
        }
        for j in range(len(dirs))
    ]
    out = {"VI_A_pdplus_online": a, "VI_B_composite": block(vi_b)}
    if excitation is not None:
        e = block(excitation)
        e["time_to_1_percent_s"] = convergence_time(excitation, 0.01).tolist()
        vals_e, _ = weak_directions(excitation)
        e["gramian_eigenvalues"] = vals_e.tolist()
        out["fourier_excitation_pdplus_online"] = e
    if ctm_ls is not None:
        c = block(ctm_ls)
        c["gains"] = dict(CTM_LS_GAINS)
        c["time_to_1_percent_s"] = convergence_time(ctm_ls, 0.01).tolist()
        out["computed_torque_online_ls"] = c
    return out
