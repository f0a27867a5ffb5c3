"""The simulator's loop is compiled once: every run hands it arguments of one numba type.

numba compiles :func:`ident.simulate._loop.integrate` (over a minute) once per argument type,
and an array's type includes whether it is read-only. ``ident compile`` compiles one run, so
every experiment, tracking controller, trajectory kind and robot must give the loop the same
type (:func:`ident._kernels.jit.canonical`); a read-only Fourier table against a read-only
quintic table once compiled it twice. The loop is replaced here by a probe that records the
types and stops the run, so nothing is compiled.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from ident.robot import load_robot
from ident.simulate import _loop
from ident.simulate.experiments import (
    EXPERIMENTS,
    TRACKING_CONTROLLERS,
    ctm_least_squares,
    excitation_run,
    paper_vi_a,
    paper_vi_b,
    run_experiment,
    tracking_run,
)
from ident.simulate.plant import Plant
from ident.trajectory import SampledTrajectory


class _Stop(Exception):
    pass


def _sampled(robot) -> SampledTrajectory:
    t = np.linspace(0.0, 1.0, 51)
    limits = robot.position_limits
    middle = np.where(np.isfinite(limits).all(axis=1), limits.mean(axis=1), 0.0)
    q = middle + 0.1 * np.sin(t)[:, None]
    dq = 0.1 * np.cos(t)[:, None] + 0 * q
    return SampledTrajectory(t, q, dq, -q + middle)


def _runs():
    for name in EXPERIMENTS:
        for robot in ("planar3", "panda"):
            yield (
                f"{name} {robot}",
                lambda n=name, r=robot: run_experiment(
                    n, Plant(load_robot(r), viscous=0.05), duration=0.01
                ),
            )
    for controller in TRACKING_CONTROLLERS:
        yield (
            f"track {controller}",
            lambda c=controller: tracking_run(
                Plant(load_robot("panda")), _sampled(load_robot("panda")), controller=c
            ),
        )
    for runner in (paper_vi_a, paper_vi_b, ctm_least_squares, excitation_run):
        yield runner.__name__, lambda f=runner: f(safety=0.5, duration=0.01)


def test_every_run_gives_the_loop_one_type(monkeypatch):
    types: dict[str, tuple] = {}
    current = [""]

    def probe(*args):
        types[current[0]] = tuple(numba.typeof(arg) for arg in args)
        raise _Stop

    monkeypatch.setattr(_loop, "integrate", probe)
    for name, run in _runs():
        current[0] = name
        with pytest.raises(_Stop):
            run()
    first = next(iter(types.values()))
    assert len(types) == 2 * len(EXPERIMENTS) + len(TRACKING_CONTROLLERS) + 4
    others = [name for name, sig in types.items() if sig != first]
    assert not others, f"these runs would compile the loop again: {others}"
    loop = first[7]
    assert all(not t.mutable for t in _arrays(loop)), "the spec's arrays are read-only views"


def _arrays(numba_type):
    if isinstance(numba_type, numba.types.Array):
        yield numba_type
    elif isinstance(numba_type, numba.types.BaseTuple):
        for member in numba_type.types:
            yield from _arrays(member)
