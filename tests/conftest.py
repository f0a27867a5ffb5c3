"""Shared fixtures: robots and random states."""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import sys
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

#: where the run's kernels compiled ahead of time live, kept between runs (the extension's
#: folder is named by the hash of the kernel sources, the compiler and the CPU)
AOT_CACHE = REPO / ".pytest_cache" / "ident-aot"


def _compile_kernels() -> None:
    """``ident compile`` into :data:`AOT_CACHE` (about 6 s once, then "up to date" in 0.3 s),
    so that the processes of the run (CLI, servers and their job workers, Dask workers) run the
    compiled kernels as after ``make setup``, not numba's JIT. Without a C compiler, or when the
    build fails (``tests/core/test_aot_kernels.py`` then says why), they run the JIT."""
    env = {**os.environ, "IDENT_CACHE_DIR": str(AOT_CACHE), "PYTHONPATH": str(REPO)}
    if not any(shutil.which(cc) for cc in ("cc", "gcc", "clang")):
        return
    subprocess.run(
        [sys.executable, "-m", "ident.cli", "compile", "--quiet"],
        env=env, cwd=REPO, capture_output=True, timeout=900,
    )  # fmt: skip


if "IDENT_CACHE_DIR" not in os.environ:
    # the run's own cache of parsed URDFs and base parameters (ident.diskcache), shared by
    # the xdist workers and the CLI subprocesses (they inherit it), never the user's; its
    # compiled kernels are those of AOT_CACHE
    _CACHE = tempfile.mkdtemp(prefix="ident-test-cache-")
    os.environ["IDENT_CACHE_DIR"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)
    _compile_kernels()
    if (AOT_CACHE / "kernels").is_dir():
        os.symlink(AOT_CACHE / "kernels", Path(_CACHE) / "kernels")


#: data the tests need that ships with the repository (each folder has its SOURCE.md)
DATA = REPO / "tests" / "data"


def shared_required() -> bool:
    """Whether a missing ``shared/`` folder fails the tests that need it instead of skipping them
    (``IDENT_REQUIRE_SHARED=1``, as CI sets)."""
    return os.environ.get("IDENT_REQUIRE_SHARED", "") not in ("", "0")


def shared_path() -> Path:
    """Where the project's ``shared/`` folder should be: ``$IDENT_SHARED``, else beside the clone.

    Does not check that it exists (for collection time); tests call :func:`shared_dir`.
    """
    env = os.environ.get("IDENT_SHARED")
    return Path(env) if env else REPO.parent / "shared"


def shared_dir(*parts: str) -> Path:
    """A path in the team's ``shared/`` folder (the GPL real robot logs, which may not ship).

    Skips the calling test with a one-line reason when the path is missing, and fails it instead
    when ``IDENT_REQUIRE_SHARED=1``: the tests that need it check against independent data and
    must not pass silently where that data is expected.
    """
    path = shared_path().joinpath(*parts)
    if not path.exists():
        reason = (
            f"needs the team's shared/{'/'.join(parts)} (real robot logs, not shipped): "
            f"put shared/ beside the clone or set IDENT_SHARED"
        )
        if shared_required():
            pytest.fail(f"{reason}; IDENT_REQUIRE_SHARED=1 makes this a failure ({path})")
        pytest.skip(reason)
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
