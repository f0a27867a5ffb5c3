"""numba's JIT for the kernels: where its on-disk cache lives, and the first-compile event.

Every kernel is ``@njit(cache=True)``: numba compiles it at its first call with new argument
types (seconds to minutes: the simulator's closed loop takes over a minute) and saves the
machine code; later processes load it in milliseconds. ``ident compile``
(:mod:`ident.cli.compile`, the recipes in :mod:`ident._kernels.warm`) does those first calls
once, for the argument types the commands use.

Cache folder
------------
:func:`folder` is ``<ident's cache>/kernels/<key>/numba-<sources>``: the environment key of
the ahead-of-time extension (:func:`ident._kernels.aot.key`: ident's version and folder,
Python, numpy, numba, llvmlite, the CPU) and the SHA-256 of :data:`SOURCES`, the files the
compiled code and its constants come from. numba's own index checks only the file of each
function, not those of the functions it calls and inlines from other files: an edit of
:mod:`ident._kernels.kinematics` would leave the simulator's cached loop running the old
code. Here any edit of a kernel source starts a new folder (``ident compile`` removes the
others).

:func:`configure`, run by :mod:`ident._kernels.flags` (which every kernel module imports before
its decorators run), points numba there, unless ``NUMBA_CACHE_DIR`` is set (numba's folder,
as given) or ident's cache is off (``IDENT_NO_CACHE``: numba's default, the ``__pycache__``
beside the sources, or its user-wide folder when that is read-only).

First-compile event
-------------------
numba fires its ``numba:compile`` event when its cache cannot serve a call (a new signature,
or nothing cached). :func:`on_first_compile` subscribes a callback: called once per process,
right before the first compilation of one of ident's kernels, with a :class:`FirstCompile`
(the kernel and an estimate of the seconds the process will spend compiling). The kernels do
no I/O: the command line (:func:`ident.cli.main`) subscribes the one-line notice.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NamedTuple

#: the modules with numba kernels, and those whose constants and named tuples they compile in
#: (tests/core/test_jit_cache.py checks that the list is complete)
SOURCES: tuple[str, ...] = (
    "_kernels/control.py",
    "_kernels/dynamics.py",
    "_kernels/flags.py",
    "_kernels/friction.py",
    "_kernels/kinematics.py",
    "_kernels/regressors.py",
    "_kernels/tree.py",
    "estimation/_recursive_kernels.py",
    "filtering/_central.py",
    "filtering/_sos.py",
    "ingest/mcap/_cdr_kernels.py",
    "ingest/mcap/cdr.py",
    "simulate/_loop.py",
    "simulate/_rigid.py",
    "simulate/estimator.py",
    "trajectory.py",
)
WARM = "warm.json"  # in :func:`folder`: the groups ``ident compile`` compiled there


class Group(NamedTuple):
    """Kernels that a family of commands uses, compiled together by ``ident compile --only``.

    Attributes
    ----------
    name : str
    what : str
        For ``ident compile``'s progress lines.
    seconds : float
        CPU seconds numba takes to compile them on the 2-core machine of
        ``benchmarks/README.md`` (the first-compile notice's estimate).
    modules : tuple of str
        The modules of the kernels that Python calls (entry points) in this group: a
        compilation that starts there is counted in this group's time.
    """

    name: str
    what: str
    seconds: float
    modules: tuple[str, ...]


GROUPS: dict[str, Group] = {
    group.name: group
    for group in (
        Group(
            "identify",
            "log decoders, filters, regressors, recursive estimators",
            60.0,
            (
                "ident.ingest.mcap._cdr_kernels",
                "ident.filtering._sos",
                "ident.filtering._central",
                "ident._kernels.regressors",
                "ident._kernels.kinematics",
                "ident._kernels.dynamics",
                "ident.estimation._recursive_kernels",
                "ident.trajectory",
            ),
        ),
        Group(
            "simulate",
            "the simulator's closed loop and controllers",
            90.0,
            (
                "ident.simulate._loop",
                "ident.simulate._rigid",
                "ident.simulate.estimator",
                "ident._kernels.control",
            ),
        ),
    )
}

_log = logging.getLogger(__name__)
_STATE: dict[str, Any] = {"configured": False, "fired": False, "groups": ()}
_SUBSCRIBERS: list[Callable[[FirstCompile], None]] = []


class FirstCompile(NamedTuple):
    """What :func:`on_first_compile`'s callbacks get.

    Attributes
    ----------
    kernel : str
        ``module.name`` of the kernel numba is about to compile.
    seconds : float
        Estimated seconds of compiling in this process: the groups it uses
        (:func:`on_first_compile`'s ``groups``, and the kernel's own) that ``ident compile``
        has not compiled for these sources.
    """

    kernel: str
    seconds: float


def sources_digest() -> str:
    """The hex SHA-256 of :data:`SOURCES` (names and bytes; a missing file counts as empty)."""
    from ident._kernels.aot import PACKAGE

    digest = hashlib.sha256(b"ident jit 1")
    for name in SOURCES:
        try:
            data = (PACKAGE / name).read_bytes()
        except OSError:
            data = b""
        for part in (name.encode(), data):
            digest.update(len(part).to_bytes(8, "little"))
            digest.update(part)
    return digest.hexdigest()


def folder() -> Path | None:
    """ident's folder for numba's cache, or None when ident's cache is off."""
    from ident._kernels import aot

    root = aot.folder()
    return None if root is None else root / f"numba-{sources_digest()[:16]}"


def cache_dir() -> Path | None:
    """Where numba caches the kernels of this process (None: beside the sources)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    return folder()


def configure() -> None:
    """Point numba's cache at :func:`folder` and listen for its compilations (once a process).

    Leaves numba's folder alone when ``NUMBA_CACHE_DIR`` is set or the cache is off. Imports
    numba (its caller, a kernel module, has).
    """
    if _STATE["configured"]:
        return
    _STATE["configured"] = True
    from numba.core import config, event

    if not os.environ.get("NUMBA_CACHE_DIR") and not config.CACHE_DIR:
        where = folder()
        if where is not None:
            config.CACHE_DIR = str(where)  # read by each kernel's decorator (its cache locator)
    event.register("numba:compile", _listener(event.Listener))


def on_first_compile(callback: Callable[[FirstCompile], None], groups: Iterable[str] = ()) -> None:
    """Call ``callback`` once, right before numba first compiles one of ident's kernels.

    ``groups``: the :data:`GROUPS` the process is going to use (for the estimate). Nothing
    is imported: the callback is kept until numba is.
    """
    _STATE["groups"] = tuple(dict.fromkeys([*_STATE["groups"], *groups]))
    _SUBSCRIBERS.append(callback)


def warmed() -> set[str]:
    """The groups ``ident compile`` compiled into :func:`cache_dir` for this environment and
    these sources (empty if none)."""
    where = cache_dir()
    if where is None:
        return set()
    try:
        record = json.loads((where / WARM).read_bytes())
        if record["stamp"] != _stamp():
            return set()
        return {name for name in record["groups"] if name in GROUPS}
    except (OSError, ValueError, KeyError, TypeError):
        return set()


def mark_warmed(names: Iterable[str]) -> None:
    """Record that the groups ``names`` are compiled in :func:`cache_dir` (``ident compile``)."""
    where = cache_dir()
    if where is None:
        return
    where.mkdir(parents=True, exist_ok=True)
    record = {"groups": sorted(warmed() | set(names)), "stamp": _stamp()}
    tmp = where / f".{WARM}.{os.getpid()}"
    tmp.write_text(json.dumps(record))
    os.replace(tmp, where / WARM)


def _stamp() -> str:
    """The environment key and the sources' digest (a ``NUMBA_CACHE_DIR`` is not named by them)."""
    from ident._kernels import aot

    return f"{aot.key()}:{sources_digest()}"


def group_of(module: str) -> str | None:
    """The group whose entry points include ``module`` (None: not one of ident's kernels)."""
    for group in GROUPS.values():
        if module in group.modules:
            return group.name
    return None


def estimate(kernel_module: str, groups: Iterable[str] = ()) -> float:
    """Seconds of compiling ahead for a process that uses ``groups`` and has to compile a
    kernel of ``kernel_module`` now: the groups not compiled yet, the kernel's own at least."""
    ready = warmed()
    todo = [name for name in groups if name in GROUPS and name not in ready]
    own = group_of(kernel_module)
    if own is not None and own not in todo:
        todo.append(own)
    return sum(GROUPS[name].seconds for name in todo) or 10.0


def _fire(kernel: str, module: str) -> None:
    if _STATE["fired"] or not _SUBSCRIBERS:
        return
    _STATE["fired"] = True
    notice = FirstCompile(kernel, estimate(module, _STATE["groups"]))
    for callback in list(_SUBSCRIBERS):
        try:
            callback(notice)
        except Exception:  # a notice never stops a compilation
            _log.debug("first-compile callback failed", exc_info=True)


def _listener(base: type) -> Any:
    """A ``numba.core.event.Listener`` that fires the first-compile event (``base``: numba's
    class, passed in so that this module imports no numba)."""

    class FirstCompileListener(base):
        def on_start(self, event: Any) -> None:
            func = getattr(event.data.get("dispatcher"), "py_func", None)
            module = getattr(func, "__module__", "") or ""
            if module == "ident" or module.startswith("ident."):
                _fire(f"{module}.{func.__qualname__}", module)

        def on_end(self, event: Any) -> None:
            pass

    return FirstCompileListener()


def canonical(value: Any) -> Any:
    """``value`` with one numba type per kind of argument: every array a read-only C-contiguous
    view (a copy only where it is not contiguous), named tuples field by field.

    numba compiles a kernel once per argument type, and an array's type includes its layout
    and whether it is read-only: a kernel spec holding a read-only array (a trajectory's frozen
    coefficients, a robot's tables) where another holds a writeable one would compile the
    simulator's loop a second time (over a minute), and ``ident compile`` would have prepared
    only one of them. For the specs of constants only (nothing written through them).
    """
    import numpy as np

    if isinstance(value, np.ndarray):
        return readonly(np.ascontiguousarray(value))
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return type(value)(*(canonical(field) for field in value))
    return value


def readonly(value: Any) -> Any:
    """A read-only view of a writeable array (no copy); anything else as it is.

    For a kernel's inputs: numba types read-only and writeable arrays apart, so callers that
    pass either hand their kernels read-only views, one type (what ``ident compile``
    compiled)."""
    import numpy as np

    if isinstance(value, np.ndarray) and value.flags.writeable:
        value = value.view()
        value.setflags(write=False)
    return value
