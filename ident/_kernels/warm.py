"""What ``ident compile`` runs to fill numba's cache: the kernels of each group, compiled once.

One recipe per group of :data:`ident._kernels.jit.GROUPS`, each compiling the kernels its
commands call from Python, with the argument types those commands give them:

- ``identify``: every kernel of the ahead-of-time table for
  :func:`~ident._kernels.aot.jit_signature` (the JIT fallback, and the parallel kernels that
  long logs switch to), the recursive estimators' steps, and the trajectories' evaluation;
- ``simulate``: a few output samples of every experiment of ``ident simulate`` on the paper's
  arm, and on a 7-DOF URDF arm the excitation run and both tracking controllers (the URDF path
  also computes an optimized excitation and the mass matrix from Python); every run hands the
  loop the one type of :func:`ident._kernels.jit.canonical`
  (tests/simulate/test_simulate_one_loop_type.py), so the first of them compiles it.

The kernels of the other commands (``predict``, ``feedforward``, ``excite``, ``export-urdf``)
are those of ``identify``. A recipe calls the library as the commands do, so that a kernel a
command's path starts calling is compiled here too; one that a recipe misses is compiled at
the command's first run, with the notice of :mod:`ident._kernels.jit`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterable

import numpy as np


def run(names: Iterable[str], progress: Callable[[str, float], None] | None = None) -> dict:
    """Run the recipes of the groups ``names`` (in :data:`RECIPES` order); seconds of each.

    ``progress(name, seconds)`` is called after each group. The groups are then recorded as
    compiled (:func:`ident._kernels.jit.mark_warmed`).
    """
    from ident._kernels import jit

    wanted = set(names)
    unknown = wanted - set(RECIPES)
    if unknown:
        raise ValueError(f"unknown kernel groups {sorted(unknown)}: expected {list(RECIPES)}")
    seconds = {}
    for name, recipe in RECIPES.items():
        if name not in wanted:
            continue
        start = time.perf_counter()
        recipe()
        seconds[name] = time.perf_counter() - start
        jit.mark_warmed([name])
        if progress is not None:
            progress(name, seconds[name])
    return seconds


def identify() -> None:
    """The table's kernels for the JIT's signature, the recursive laws, trajectories."""
    from ident._kernels import aot
    from ident._kernels.exports import EXPORTS

    for export in EXPORTS:
        aot.kernel(export.name).dispatcher().compile(aot.jit_signature(export))
    _recursive_laws()
    _trajectories()


def _recursive_laws() -> None:
    from ident.estimation import recursive

    rng = np.random.default_rng(0)
    p, g, n = 3, 2, 8
    A, y = rng.normal(size=(n, g, p)), rng.normal(size=n * g).reshape(n, g)
    state = recursive.initial_state(p, g, covariance=10.0)
    for update in recursive.UPDATES:
        recursive.rls_step(state, A, y, update=update, record_every=2)
        recursive.kalman_step(state, A, y, update=update, process_noise=1e-6, record_every=2)
    plain = recursive.initial_state(p, g)
    recursive.gradient_step(plain, A, y, gain=np.ones(p), dt=1e-3, record_every=2)


def _trajectories() -> None:
    from ident.trajectory import SampledTrajectory, fourier_excitation, paper_maneuver

    t = np.linspace(0.0, 1.0, 5)
    samples = np.zeros((5, 2))
    for trajectory in (
        paper_maneuver(2),
        fourier_excitation(2, period=1.0, seed=0),
        SampledTrajectory(t, samples, samples, samples),
    ):
        trajectory.evaluate(t)


def simulate() -> None:
    """A few samples of every experiment on the paper's arm, and on the Panda the excitation
    run (the URDF path: an optimized excitation, the mass matrix for the gains) and both
    tracking controllers: every run gives the loop the same type, so the first compiles it."""
    from ident.robot import load_robot, planar3
    from ident.simulate.experiments import (
        EXPERIMENTS,
        TRACKING_CONTROLLERS,
        run_experiment,
        tracking_run,
    )
    from ident.simulate.plant import Plant
    from ident.trajectory import SampledTrajectory

    short = {"duration": 0.004, "rate": 1000.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # statistics of 5 samples
        for name in EXPERIMENTS:
            run_experiment(name, Plant(planar3()), **short)
        panda = load_robot("panda")
        run_experiment("excitation", Plant(panda), **short)
        for robot in (planar3(), panda):
            t = np.linspace(0.0, 0.01, 11)
            limits = robot.position_limits
            middle = np.where(np.isfinite(limits).all(axis=1), limits.mean(axis=1), 0.0)
            q = np.tile(middle, (t.size, 1))
            still = SampledTrajectory(t, q, np.zeros_like(q), np.zeros_like(q))
            for controller in TRACKING_CONTROLLERS:
                tracking_run(Plant(robot, viscous=0.1), still, controller=controller, **short)


RECIPES: dict[str, Callable[[], None]] = {"identify": identify, "simulate": simulate}
