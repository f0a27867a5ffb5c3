"""Start-up hook of every Python process the tests start: tests/conftest.py puts this folder
first on ``PYTHONPATH``. It makes numba compile each kernel once per test run
(tests/_site/_ident_compile_lock.py), then runs the ``sitecustomize`` it shadows, if any."""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys

try:
    from _ident_compile_lock import install_lazily

    install_lazily()
except Exception:  # never stop a process from starting: it then compiles as usual
    pass

_here = os.path.dirname(os.path.abspath(__file__))
_rest = [p for p in sys.path if os.path.abspath(p or os.curdir) != _here]
_spec = importlib.machinery.PathFinder.find_spec("sitecustomize", _rest)
if _spec is not None and _spec.loader is not None:
    _module = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(_module)
