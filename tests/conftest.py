"""Shared fixtures: robots and random states."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ident.robot import datasets_dir, planar3
from tests._site._ident_compile_lock import install as install_compile_lock

REPO = Path(__file__).resolve().parents[1]
SITE = Path(__file__).resolve().parent / "_site"
"""Start-up hook of the processes the tests start (``sitecustomize``), first on their path."""

install_compile_lock()  # this process: numba compiles each kernel once per run, see the module
if str(SITE) not in os.environ.get("PYTHONPATH", "").split(os.pathsep):
    # and every Python process the tests start (they inherit the environment)
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(SITE), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    )

if "IDENT_CACHE_DIR" not in os.environ:
    # the run's own cache of parsed URDFs and base parameters (ident.diskcache), shared by
    # the xdist workers and the CLI subprocesses (they inherit it), never the user's
    _CACHE = tempfile.mkdtemp(prefix="ident-test-cache-")
    os.environ["IDENT_CACHE_DIR"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)


def shared_path() -> Path:
    """Where the project's ``shared/`` folder should be: ``$IDENT_SHARED``, else beside the clone.

    Does not check that it exists (for collection time); tests call :func:`shared_dir`.
    """
    env = os.environ.get("IDENT_SHARED")
    return Path(env) if env else REPO.parent / "shared"


def shared_dir() -> Path:
    """The project's ``shared/`` folder (team data, real bags, reference numbers).

    Fails the calling test when the folder is missing: the tests that need it check against
    independent data and must not pass silently without it.
    """
    path = shared_path()
    if not path.is_dir():
        pytest.fail(f"shared/ folder not found: expected {path} beside the clone or IDENT_SHARED")
    return path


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
