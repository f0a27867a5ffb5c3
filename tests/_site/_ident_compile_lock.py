"""Each numba kernel compiled by one process of the test run while the others wait, then load it.

The xdist workers and every Python process the tests start (CLI calls, live servers and
their job workers, Dask workers) share numba's cache (``__pycache__`` beside the sources);
without this they all compile the kernels they meet at the same time (the simulator's loop
for minutes on a fresh clone, once per process). A file lock per kernel (keyed by its source
file and name) is held while one process compiles; the others then find the result in the
cache. No deadlock: a process takes the locks along the call graph (caller, then callee), a
DAG, and numba's own compiler lock first, so its threads never hold two.

:func:`install` patches numba's ``Dispatcher.compile`` in this process; :func:`install_lazily`
does so when numba's dispatcher is first imported (tests/_site/sitecustomize.py, so that a
process that never imports numba does not pay for it).
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys


def install(dispatcher=None) -> None:
    """Patch ``Dispatcher.compile`` (of ``dispatcher``, the class, else numba's) to lock."""
    import hashlib  # here, not at start-up: most processes never import numba
    import tempfile
    from pathlib import Path

    try:
        import fcntl

        from numba.core.compiler_lock import global_compiler_lock

        if dispatcher is None:
            from numba.core.dispatcher import Dispatcher as dispatcher
    except ImportError:  # not POSIX, or numba moved its internals: compile as usual
        return
    if getattr(dispatcher.compile, "_ident_locked", False):
        return
    folder = Path(tempfile.gettempdir()) / "ident-numba-compile-locks"
    folder.mkdir(exist_ok=True)
    compile_ = dispatcher.compile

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

    compile._ident_locked = True
    dispatcher.compile = compile


class _OnDispatcherImport(importlib.abc.MetaPathFinder):
    """Runs :func:`install` right after ``numba.core.dispatcher`` is first executed."""

    NAME = "numba.core.dispatcher"

    def find_spec(self, name, path, target=None):
        if name != self.NAME:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_install(module):
            exec_module(module)
            install(module.Dispatcher)

        spec.loader.exec_module = exec_and_install
        return spec


def install_lazily() -> None:
    """:func:`install` now if numba's dispatcher is imported, else at its first import."""
    if _OnDispatcherImport.NAME in sys.modules:
        install()
    elif not any(isinstance(f, _OnDispatcherImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _OnDispatcherImport())
