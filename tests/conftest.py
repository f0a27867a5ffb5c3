"""Shared fixtures: robots and random states."""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ident.robot import datasets_dir, planar3

REPO = Path(__file__).resolve().parents[1]


def _compile_each_kernel_once() -> None:
    """Let one test process compile a numba kernel while the other waits, then loads it.

    The xdist workers share numba's cache (``__pycache__`` beside the sources); without this
    both compile the kernels they meet at the same time (the simulator's loop for minutes on a
    fresh clone). A file lock per kernel (keyed by its source file and name) is held while one
    process compiles; the other then finds the result in the cache. No deadlock: a process
    takes the locks along the call graph (caller, then callee), a DAG, and numba's own
    compiler lock first, so its threads never hold two.
    """
    try:
        import fcntl

        from numba.core.compiler_lock import global_compiler_lock
        from numba.core.dispatcher import Dispatcher
    except ImportError:  # not POSIX, or numba moved its internals: compile as usual
        return
    folder = Path(tempfile.gettempdir()) / "ident-numba-compile-locks"
    folder.mkdir(exist_ok=True)
    compile_ = Dispatcher.compile

    held: set[str] = set()  # by this process (one thread at a time: numba's lock is taken)

    def compile(self, sig):
        code = self.py_func.__code__
        key = f"{code.co_filename}:{self.py_func.__qualname__}"
        with global_compiler_lock:
            if key in held:  # a kernel compiled again inside its own compilation
                return compile_(self, sig)
            name = hashlib.sha1(key.encode()).hexdigest() + ".lock"
            with open(folder / name, "a") as fh:
                fcntl.flock(fh, fcntl.LOCK_EX)  # released when the file closes
                held.add(key)
                try:
                    return compile_(self, sig)
                finally:
                    held.discard(key)

    Dispatcher.compile = compile


_compile_each_kernel_once()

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
