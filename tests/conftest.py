"""Shared fixtures: robots and random states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ident.robot import datasets_dir, planar3

REPO = Path(__file__).resolve().parents[1]


def shared_dir() -> Path:
    """The project's ``shared/`` folder, beside the clone (CI) or at /work/shared."""
    for candidate in (REPO.parent / "shared", Path("/work/shared")):
        if candidate.is_dir():
            return candidate
    pytest.skip("shared/ folder not found beside the clone")


def bundled_robot(stem: str):
    from ident.robot.urdf import from_urdf

    return from_urdf(datasets_dir() / "robots" / f"{stem}.urdf")


@pytest.fixture(params=["planar3", "ur5", "panda", "puma560", "rpr"])
def any_robot(request):
    """Every kind of robot the core must handle: planar, 6-DOF, 7-DOF, PUMA, prismatic."""
    return planar3() if request.param == "planar3" else bundled_robot(request.param)


def random_states(robot, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    k = robot.n_joints
    return (
        rng.uniform(-2.0, 2.0, (n, k)),
        rng.normal(size=(n, k)),
        rng.normal(size=(n, k)),
    )
