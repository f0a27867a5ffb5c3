"""Compile the kernels of :data:`~ident._kernels.exports.EXPORTS` ahead of time: ``ident compile``.

:func:`build` compiles the numba kernels themselves (no second copy of their code) with
``numba.pycc`` into one Python extension in :func:`ident._kernels.aot.folder`, and writes the
manifest :mod:`ident._kernels.aot` checks before it loads it: the environment key, the
library's size and time stamp, and the SHA-256 of every source the machine code comes from (the
kernel modules and the ident modules they import).

- A kernel without ``prange`` is exported through a one-line wrapper that calls the numba
  function, so it is compiled with its own options (``fastmath`` flags): the machine code, and
  the results, are those of the JIT. A ``prange`` kernel is exported as its Python function,
  whose loop then runs serially (its own body only splits the samples into chunks; the chunk
  functions it calls keep their options).
- The code is compiled for this CPU with the JIT's feature set (``pycc`` would otherwise take
  the CPU model's defaults), as numba's cache is.
- The exported signatures take the JIT's argument types
  (:func:`~ident._kernels.aot.jit_signature`, inputs read-only): the numba functions the
  extension's code calls are compiled, and saved in numba's cache, once for both.
- A C compiler is needed (``pycc`` links the extension with it); without one the build fails
  with a :class:`~ident.errors.KernelBuildError`, ``ident compile`` says so and fills numba's
  cache instead, and the kernels run JIT-compiled from it.

Takes about 40 s of CPU from nothing on the 2-core machine of ``benchmarks/README.md``.
``numba.pycc`` is pending deprecation in numba (0.57-0.68; numba is pinned below 0.69); the
day it goes, the build fails cleanly and numba's cache, filled by the same ``ident compile``,
replaces it (docs/kernels.md: the decision and why).
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import inspect
import json
import os
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ident._kernels import aot
from ident._kernels.exports import EXPORTS, ArraySpec, Export, parse, returned
from ident.errors import KernelBuildError


class BuildResult(NamedTuple):
    """What :func:`build` did.

    Attributes
    ----------
    library : Path
        The extension.
    exports : tuple of str
        The kernels it holds.
    seconds : float
        Wall time of the compilation (0 when it was up to date).
    compiled : bool
        False when a current extension was there already (nothing done).
    """

    library: Path
    exports: tuple[str, ...]
    seconds: float
    compiled: bool


def build(*, force: bool = False) -> BuildResult:
    """Compile the extension of this environment, unless a current one exists (or ``force``).

    Raises
    ------
    KernelBuildError
        The cache is off (``IDENT_NO_CACHE``), or the compilation failed (no C compiler, no
        ``numba.pycc``).
    """
    where = aot.folder()
    if where is None:
        raise KernelBuildError(
            "the cache is off (IDENT_NO_CACHE): nowhere to keep compiled kernels"
        )
    where.mkdir(parents=True, exist_ok=True)
    with lock(where / ".build.lock"):
        if not force:
            try:
                manifest = aot.manifest(where)
                library = where / manifest["library"]["file"]
                return BuildResult(library, tuple(manifest["exports"]), 0.0, False)
            except (OSError, ValueError, KeyError, TypeError):
                pass  # missing or stale: compile
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(dir=where, prefix=".build-") as tmp:
            name = _compile(Path(tmp))
            library = where / name
            os.replace(Path(tmp) / name, library)
        seconds = time.perf_counter() - start
        stat = library.stat()
        manifest = {
            "key": aot.key(),
            "library": {"file": name, "stat": [stat.st_size, stat.st_mtime_ns]},
            "exports": [export.name for export in EXPORTS],
            "sources": aot.source_digests(sources()),
            "seconds": round(seconds, 3),
        }
        _write_atomic(where / aot.MANIFEST, json.dumps(manifest, indent=1))
    return BuildResult(library, tuple(manifest["exports"]), seconds, True)


def sources() -> list[str]:
    """The files the machine code comes from, relative to the ``ident`` folder.

    The kernel modules of :data:`EXPORTS`, the ident modules they import at module level
    (constants, named tuples, the kernels they call), transitively, and the two modules that say
    how they are compiled (the table and this one).
    """
    todo = [export.module for export in EXPORTS]
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(_module_imports(name))
    files = {_file(name) for name in seen} | {_file(__name__), _file(EXPORTS_MODULE)}
    return sorted(files)


EXPORTS_MODULE = "ident._kernels.exports"


def _compile(output: Path) -> str:
    """Compile every export into ``output``; returns the library's file name."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # NumbaPendingDeprecationWarning of numba.pycc
            from numba.pycc import CC
        cc = CC(aot.EXTENSION)
    except (ImportError, RuntimeError) as exc:  # no numba.pycc; no working C compiler
        raise KernelBuildError(f"cannot compile the kernels ahead of time: {exc}") from None
    cc.output_dir = str(output)
    cc.target_cpu = "host"
    for export in EXPORTS:
        dispatcher = getattr(importlib.import_module(export.module), export.name)
        cc.export(export.name, _signature(export))(_entry(dispatcher, export))
    try:
        with _host_features():
            cc.compile()
    except Exception as exc:  # a compiler or linker failure of any kind
        raise KernelBuildError(f"compiling the kernels ahead of time failed: {exc}") from exc
    return cc.output_file


def _entry(dispatcher: Any, export: Export) -> Callable[..., Any]:
    """The Python function ``pycc`` compiles for ``export``."""
    if export.parallel:
        return dispatcher.py_func
    params = ", ".join(inspect.signature(dispatcher.py_func).parameters)
    namespace = {"kernel": dispatcher}
    exec(f"def {export.name}({params}):\n    return kernel({params})\n", namespace)
    return namespace[export.name]


def _signature(export: Export) -> Any:
    """The JIT's argument types (:func:`~ident._kernels.aot.jit_signature`: inputs read-only),
    so that the numba functions the extension's code calls are compiled, and cached, once for
    both."""
    from numba import from_dtype, types

    def numba_type(spec: str) -> Any:  # of a returned value: new arrays and integers
        parsed = parse(spec)
        if isinstance(parsed, ArraySpec):
            return types.Array(from_dtype(np.dtype(parsed.dtype)), parsed.ndim, "C")
        return {"i8": types.int64, "f8": types.float64, "b1": types.boolean}[parsed]

    out = returned(export)
    result = types.Tuple.from_types([numba_type(s) for s in out]) if out else types.void
    return result(*aot.jit_signature(export))


@contextlib.contextmanager
def _host_features() -> Iterator[None]:
    """Compile ahead of time for the JIT's CPU features (pycc takes the model's defaults)."""
    from numba.core import codegen

    original = codegen.AOTCPUCodegen._customize_tm_features
    codegen.AOTCPUCodegen._customize_tm_features = codegen.CPUCodegen._get_host_cpu_features
    try:
        yield
    finally:
        codegen.AOTCPUCodegen._customize_tm_features = original


@contextlib.contextmanager
def lock(path: Path) -> Iterator[None]:
    """One build at a time per folder (POSIX file lock; elsewhere no lock)."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)  # released when the file closes
        yield


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=".manifest.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _file(module: str) -> str:
    """``ident.a.b`` -> ``a/b.py`` (relative to the ``ident`` folder)."""
    parts = module.split(".")[1:]
    path = Path(*parts).with_suffix(".py") if parts else Path("__init__.py")
    if not (aot.PACKAGE / path).is_file():
        path = Path(*parts, "__init__.py")
    return path.as_posix()


def _module_imports(module: str) -> list[str]:
    """The ident modules ``module`` imports at its top level (not under ``if``, not lazily)."""
    tree = ast.parse((aot.PACKAGE / _file(module)).read_text(encoding="utf-8"))
    found = []
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ident"):
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"  # a submodule, or a name of the module
                found.append(sub if (aot.PACKAGE / _file(sub)).is_file() else node.module)
        elif isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.startswith("ident")]
    return found
