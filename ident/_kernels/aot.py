"""The compiled kernels of a command, ahead of time when built, else numba's JIT: :func:`kernel`.

numba costs a fresh process about 0.5 s of CPU before the first kernel runs (importing numba,
then, at the first call, its type registries and the cached machine code), more than the work
of identifying a 20 s log. ``ident compile`` (:mod:`ident._kernels.build`) compiles the kernels
of the identification path (:data:`~ident._kernels.exports.EXPORTS`: the MCAP decoders, the
second-order sections, the regressors) once into a Python extension in the user's cache
(:mod:`ident.diskcache`); importing it takes a millisecond and no numba.

:func:`kernel` gives a callable that runs, per call:

- the compiled function of the extension, when it was built for this environment (ident,
  Python, numpy, numba and llvmlite versions, machine and CPU features: :func:`key`) from the
  kernel sources as they are now (their SHA-256 in the manifest) and the arguments have the
  exact types it was compiled for (:mod:`ident._kernels.exports`);
- otherwise the numba kernel, imported at that moment, compiled or loaded from numba's cache as
  before: the reference, with bit-identical results (the tests compare them), and the fallback
  for everything (no extension, no compiler, a stale extension, other argument types,
  ``IDENT_NO_AOT=1`` or ``IDENT_NO_CACHE=1``). Arguments of the table's types reach it in one
  numba type, :func:`jit_signature` (inputs as read-only views, scalars as Python numbers), so
  that numba compiles each kernel once and ``ident compile`` can prepare exactly that
  signature in numba's cache (:mod:`ident._kernels.jit`).

``prange`` kernels run serially ahead of time. On the 20 s log that saves numba's start-up
(0.5 s) for 0.02 s more kernel time; on a long log, or in a long-lived process, the threads
pay. The rule is the ski-rental one: once the serial calls of the parallel kernels have taken
what switching would save, numba's start-up :data:`STARTUP` over the fraction ``1 - 1/cpus``
of the kernel time that the threads remove (1 s on 2 CPUs, 0.57 s on 8), the rest of the
process runs them JIT-compiled in parallel. Whatever the length of the work, that costs at
most about twice the time of the better of the two choices made in advance.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import logging
import os
import sys
from collections.abc import Callable
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path
from time import perf_counter
from types import ModuleType
from typing import Any

import numpy as np

from ident import diskcache
from ident._kernels.exports import BY_NAME, TREE, ArraySpec, Export, parse
from ident._kernels.tree import KinematicTree
from ident._version import __version__

ENV_OFF = "IDENT_NO_AOT"
EXTENSION = "ident_aot_kernels"  # the extension's module name (its PyInit_ symbol)
MANIFEST = "manifest.json"
#: s of CPU that numba's start-up costs a process (import 0.15-0.3 s, first dispatch 0.2-0.35,
#: loading the cached kernels), measured on the 2-core machine of benchmarks/README.md
STARTUP = 0.5

PACKAGE = Path(__file__).resolve().parents[1]  # the ``ident`` folder: manifest paths are in it
_log = logging.getLogger(__name__)
_LOADED: dict[str, ModuleType | None] = {}
_SERIAL = [0.0]  # s spent in serial calls of parallel kernels in this process


def key() -> str:
    """The hex SHA-256 of what the extension's machine code depends on besides the sources.

    ident's version and folder (two checkouts keep one extension each), the interpreter,
    numpy's version, numba's and llvmlite's version files (read, not imported), the extension
    suffix (platform, ABI) and the CPU (model and feature flags: the code is compiled for this
    CPU, like numba's own cache).
    """
    digest = hashlib.sha256(f"ident {__version__} aot 1".encode())
    parts = [str(PACKAGE), sys.version, sys.implementation.cache_tag or "", EXTENSION_SUFFIXES[0]]
    parts += [np.__version__, _version_file("numba"), _version_file("llvmlite"), _cpu()]
    for part in parts:
        data = part.encode()
        digest.update(len(data).to_bytes(8, "little"))
        digest.update(data)
    return digest.hexdigest()


def folder() -> Path | None:
    """Where the extension of this environment lives, or None (``IDENT_NO_CACHE``)."""
    root = diskcache.folder()
    return None if root is None else root / "kernels" / key()[:24]


def source_digests(files: list[str]) -> dict[str, str]:
    """SHA-256 of each file, by its path relative to the ``ident`` package folder."""
    return {name: hashlib.sha256((PACKAGE / name).read_bytes()).hexdigest() for name in files}


def extension() -> ModuleType | None:
    """The extension of this process (loaded once), or None when there is none that fits."""
    if "module" not in _LOADED:
        _LOADED["module"] = _load()
    return _LOADED["module"]


def manifest(where: Path) -> dict[str, Any]:
    """The manifest of the extension in ``where`` if that extension is current.

    Raises
    ------
    FileNotFoundError
        Nothing built there.
    ValueError
        Built for another environment, or from other kernel sources, or changed since.
    """
    record = json.loads((where / MANIFEST).read_bytes())
    if not isinstance(record, dict) or record.get("key") != key():
        raise ValueError("built for another environment")
    stat = (where / record["library"]["file"]).stat()
    if [stat.st_size, stat.st_mtime_ns] != record["library"]["stat"]:
        raise ValueError("the library changed since it was built")
    if source_digests(list(record["sources"])) != record["sources"]:
        raise ValueError("the kernel sources changed since (run `ident compile`)")
    return record


def load(where: Path) -> ModuleType:
    """Import the extension in ``where`` after checking that it is current (:func:`manifest`).

    Raises
    ------
    FileNotFoundError, ValueError
        As :func:`manifest`.
    ImportError
        The library does not load.
    """
    spec = importlib.util.spec_from_file_location(
        EXTENSION, where / manifest(where)["library"]["file"]
    )
    if spec is None or spec.loader is None:
        raise ImportError(f"not an extension module in {where}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _load() -> ModuleType | None:
    if os.environ.get(ENV_OFF, "").strip() not in ("", "0"):
        return None
    where = folder()
    if where is None:
        return None
    try:
        return load(where)
    except FileNotFoundError:
        _log.debug("no ahead-of-time kernels in %s: numba JIT (run `ident compile`)", where)
    except (OSError, ValueError, KeyError, TypeError, ImportError) as exc:
        _log.debug("ahead-of-time kernels in %s not used: %s", where, exc)
    return None


class Kernel:
    """One kernel: call it like the numba function (see the module docstring for which runs).

    Parameters
    ----------
    export : Export
        The kernel's entry in :data:`~ident._kernels.exports.EXPORTS`.
    module : module, optional
        The extension to take it from (default: this process's, :func:`extension`).
    """

    __slots__ = ("_aot", "_call", "_checks", "_converts", "_jit", "_module", "export")

    def __init__(self, export: Export, module: ModuleType | None = None):
        self.export = export
        self._module = module
        self._checks = tuple(_check(parse(spec)) for spec in export.args)
        self._converts = tuple(_convert(parse(spec)) for spec in export.args)
        self._aot: Callable[..., Any] | None = None
        self._jit: Callable[..., Any] | None = None
        self._call: Callable[..., Any] = self._first

    def __call__(self, *args: Any) -> Any:
        return self._call(*args)

    @property
    def ahead_of_time(self) -> bool:
        """Whether calls with the compiled types run the extension (False: the JIT)."""
        module = self._module or extension()
        return module is not None and hasattr(module, self.export.name)

    def jit(self) -> Callable[..., Any]:
        """The numba kernel, called with the arguments in :func:`jit_signature`'s types
        (imports numba and its module)."""
        if self._jit is None:
            dispatcher = self.dispatcher()
            convert = self._converts

            def call(*args: Any) -> Any:
                if len(args) == len(convert):
                    args = tuple(c(v) for c, v in zip(convert, args, strict=True))
                return dispatcher(*args)

            self._jit = call
        return self._jit

    def dispatcher(self) -> Any:
        """The numba function itself (imports numba and its module)."""
        return getattr(importlib.import_module(self.export.module), self.export.name)

    def fits(self, args: tuple) -> bool:
        """Whether ``args`` have exactly the types the extension was compiled for."""
        return len(args) == len(self._checks) and all(
            check(value) for check, value in zip(self._checks, args, strict=True)
        )

    def _first(self, *args: Any) -> Any:
        if self.ahead_of_time:
            self._aot = getattr(self._module or extension(), self.export.name)
            self._call = self._parallel if self.export.parallel else self._serial
        else:
            self._call = self.jit()
        return self._call(*args)

    def _serial(self, *args: Any) -> Any:
        if self.fits(args):
            return self._aot(*args)
        return self.jit()(*args)

    def _parallel(self, *args: Any) -> Any:
        if _SERIAL[0] >= serial_budget():
            self._call = self.jit()  # the threads pay from here on
            return self._call(*args)
        if not self.fits(args):
            return self.jit()(*args)
        start = perf_counter()
        try:
            return self._aot(*args)
        finally:
            _SERIAL[0] += perf_counter() - start


_KERNELS: dict[str, Kernel] = {}


def kernel(name: str) -> Kernel:
    """The :class:`Kernel` of ``name`` (an entry of :data:`~ident._kernels.exports.EXPORTS`).

    Cheap and without numba: nothing is loaded before the first call.
    """
    if name not in _KERNELS:
        _KERNELS[name] = Kernel(BY_NAME[name])
    return _KERNELS[name]


def serial_budget() -> float:
    """s of serial calls of the parallel kernels before they run on numba's threads."""
    cpus = _cpus()
    return STARTUP / (1.0 - 1.0 / cpus) if cpus > 1 else float("inf")


def _check(spec: ArraySpec | str) -> Callable[[Any], bool]:
    if isinstance(spec, ArraySpec):
        return _array_check(spec)
    if spec == "i8":
        return lambda v: isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)
    if spec == "f8":
        return lambda v: isinstance(v, float)  # np.float64 too
    if spec == "b1":
        return lambda v: isinstance(v, bool | np.bool_)
    if spec == "tree":
        fields = tuple(_array_check(parse(s)) for s in TREE)
        return lambda v: (
            type(v) is KinematicTree
            and all(check(field) for check, field in zip(fields, v, strict=True))
        )
    raise ValueError(f"unknown argument spec {spec!r}")


def jit_signature(export: Export) -> tuple[Any, ...]:
    """The numba argument types :meth:`Kernel.jit` calls ``export``'s numba kernel with:
    C-contiguous arrays, read-only but for the outputs (the tree's fields too), int64, float64
    and bool scalars. Imports numba."""
    from numba import from_dtype, types

    def numba_type(spec: str) -> Any:
        parsed = parse(spec)
        if isinstance(parsed, ArraySpec):
            dtype = from_dtype(np.dtype(parsed.dtype))
            return types.Array(dtype, parsed.ndim, "C", readonly=not parsed.output)
        if parsed == "tree":
            return types.NamedTuple([numba_type(s) for s in TREE], KinematicTree)
        return {"i8": types.int64, "f8": types.float64, "b1": types.boolean}[parsed]

    return tuple(numba_type(spec) for spec in export.args)


def _convert(spec: ArraySpec | str) -> Callable[[Any], Any]:
    """Puts an argument of ``spec``'s kind into :func:`jit_signature`'s type when that costs no
    copy (a read-only view of an input array, a Python number); anything else as it is."""
    if isinstance(spec, ArraySpec):
        if spec.output:
            return lambda v: v
        return _readonly
    if spec == "i8":
        return lambda v: int(v) if isinstance(v, np.integer) else v
    if spec == "f8":
        return lambda v: float(v) if isinstance(v, float | np.floating | int) else v
    if spec == "b1":
        return lambda v: bool(v) if isinstance(v, np.bool_) else v
    if spec == "tree":
        return lambda v: KinematicTree(*map(_readonly, v)) if type(v) is KinematicTree else v
    raise ValueError(f"unknown argument spec {spec!r}")


def _readonly(value: Any) -> Any:
    if isinstance(value, np.ndarray) and value.flags.writeable:
        value = value.view()
        value.setflags(write=False)
    return value


def _array_check(spec: ArraySpec) -> Callable[[Any], bool]:
    dtype, ndim, output = np.dtype(spec.dtype), spec.ndim, spec.output

    def check(value: Any) -> bool:
        if not isinstance(value, np.ndarray) or value.dtype != dtype or value.ndim != ndim:
            return False
        flags = value.flags
        return flags.c_contiguous and flags.aligned and (flags.writeable or not output)

    return check


def _version_file(package: str) -> str:
    """The text of ``package/_version.py``, found without importing the package ("" if none)."""
    try:
        spec = importlib.util.find_spec(package)
        return Path(spec.origin).with_name("_version.py").read_text()
    except (AttributeError, OSError, TypeError, ValueError):
        return ""


def _cpu() -> str:
    """The CPU model and feature flags (Linux), else the machine name."""
    machine = os.uname().machine if hasattr(os, "uname") else ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            lines = [line for line in fh.read().split("\n\n")[0].splitlines()]
    except OSError:
        return machine
    wanted = ("model name", "flags", "Features", "CPU part", "isa", "cpu model")
    return machine + "\n" + "\n".join(ln for ln in lines if ln.split(":")[0].strip() in wanted)


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1
