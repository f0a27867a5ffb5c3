"""Run the CLI in child processes: one fresh interpreter per call (:func:`run_cli`), or
calls forked from one interpreter that imported the CLI once (:func:`run_cli_many`,
:func:`run_forked`).

A forked call is a real process with its own exit code, stdout and stderr (file descriptors
1 and 2), peak memory and wall time, running ``ident.cli.main()`` like the console script
does; forking skips only the imports, the loading of the compiled readers and kernels and the
commands' first-call set-up (1.5-4 s per call on a loaded machine). The fork server
(tests/cli_driver.py) is started once per test process and reused by every call.
"""

from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

DRIVER = Path(__file__).with_name("cli_driver.py")


@dataclass(frozen=True)
class CliRun:
    """What one CLI call did."""

    args: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str
    seconds: float = float("nan")  # wall time of the call (forked calls only)
    peak_rss_mb: float = float("nan")  # peak RSS of the process (forked calls only), MiB
    timed_out: bool = False  # killed after its timeout (forked calls only)


def run_cli(*args: str, timeout: float = 300.0, cwd: Path | None = None) -> CliRun:
    """``python -m ident.cli args...`` in a fresh interpreter."""
    proc = subprocess.run(
        [sys.executable, "-m", "ident.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )
    return CliRun(tuple(args), proc.returncode, proc.stdout, proc.stderr)


class _ForkServer:
    """The test process's one fork server (tests/cli_driver.py), started on first use."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None
        self.lock = threading.Lock()

    def _start(self) -> subprocess.Popen:
        proc = subprocess.Popen(
            [sys.executable, str(DRIVER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            encoding="utf-8",
        )
        if not proc.stdout.readline():
            raise RuntimeError(f"the CLI fork server did not start (exit {proc.wait()})")
        return proc

    def run(self, args: list[str], timeout: float) -> CliRun:
        request = {"args": list(args), "env": dict(os.environ), "cwd": os.getcwd(),
                   "timeout": timeout}  # fmt: skip
        with self.lock:
            if self.proc is None or self.proc.poll() is not None:
                self.proc = self._start()
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the CLI fork server died (exit {self.proc.wait()})")
        a = json.loads(line)
        return CliRun(tuple(args), a["code"], a["stdout"], a["stderr"], a["seconds"],
                      a["peak_rss_mb"], a["timed_out"])  # fmt: skip

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


_SERVER = _ForkServer()
atexit.register(_SERVER.close)


def run_forked(*args: str, timeout: float = 300.0) -> CliRun:
    """``ident args...`` in a process forked from the fork server (this process's environment
    and working directory); killed after ``timeout`` s (``timed_out``)."""
    return _SERVER.run(list(args), timeout)


def run_cli_many(cases: list[list[str]], timeout: float = 300.0) -> list[CliRun]:
    """Each ``args`` of ``cases`` as ``ident args...`` in its own forked process."""
    return [run_forked(*args, timeout=timeout) for args in cases]


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def one_error_line(run: CliRun) -> str:
    """The one ``error:`` line of a call that failed on bad input (exit 1, no traceback, no
    usage box, nothing else on stderr but one-line warnings)."""
    assert run.returncode == 1, (run.args, run.returncode, run.stderr)
    assert "Traceback" not in run.stderr and "Usage:" not in run.stderr, (run.args, run.stderr)
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    errors = error_lines(run.stderr)
    assert len(errors) == 1, (run.args, run.stderr)
    assert all(line.startswith(("error: ", "warning: ")) for line in lines), run.stderr
    return errors[0]
