"""Start-up of a job worker process: it dies with its server, whatever kills the server.

Two guards, because either alone can miss: ``PR_SET_PDEATHSIG`` (Linux: the kernel sends
SIGKILL when the thread that spawned the worker ends; the job runner spawns from its own
long-lived thread) and a watchdog thread that exits when the parent PID changes (the worker
was re-parented: the server is gone), on every platform.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import tempfile
import threading
import time

PR_SET_PDEATHSIG = 1
WATCH_EVERY_S = 0.5


def _parent_death_signal() -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl: the watchdog still covers it
        pass


def _watch(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(70)
        time.sleep(WATCH_EVERY_S)


def init_worker(parent: int, scratch: str | None = None) -> None:
    """``ProcessPoolExecutor`` initializer: exit as soon as ``parent`` (the server) is gone;
    temporary files (a zipped bag extracted) in ``scratch``, the server's own temporary folder
    in its data folder, which the next start-up cleans if a crash leaves anything there."""
    if scratch is not None:
        tempfile.tempdir = scratch
    _parent_death_signal()
    if os.getppid() != parent:  # the server died while this process started
        os._exit(70)
    threading.Thread(target=_watch, args=(parent,), daemon=True, name="parent-watch").start()


def ready() -> int:
    """Run at a worker's start: import what a job needs, so that a job's time limit counts the
    job only; returns the worker's PID."""
    # pandas: the CSV readers take it once imported (a job's logs parse 4x faster per byte)
    import pandas  # noqa: F401

    import ident.identification
    import ident.ingest  # noqa: F401
    import ident_service.robots
    import ident_service.worker  # noqa: F401

    return os.getpid()
