"""Run the CLI in child processes: one fresh interpreter per call (:func:`run_cli`), or many
calls forked from one interpreter that imported the CLI once (:func:`run_cli_many`).

A forked call is a real process with its own exit code, stdout and stderr (file descriptors
1 and 2), running ``ident.cli.main()`` like the console script does; forking skips only the
imports and the loading of the compiled readers (several seconds per call on a loaded
machine).
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

_DRIVER = r"""
import json, os, sys, tempfile
import ident.cli, ident.ingest, ident.identification, ident.robot.urdf  # the imports, once
import ident.estimation, ident.feedforward, ident.report.identification  # (the lazy ones too)
from ident.robot import datasets_dir, planar3
for name in ("planar3_excitation.mcap", "planar3_excitation.csv"):  # compiled kernels, once
    ident.ingest.read_log(datasets_dir() / "logs" / name, robot=planar3())
    ident.ingest.inspect_file(datasets_dir() / "logs" / name)
cases = json.loads(sys.stdin.read())
out = []
for args in cases:
    fd_out, name_out = tempfile.mkstemp()
    fd_err, name_err = tempfile.mkstemp()
    pid = os.fork()
    if pid == 0:
        os.dup2(fd_out, 1)
        os.dup2(fd_err, 2)
        sys.argv = ["ident", *args]
        code = 0
        try:
            ident.cli.main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:
            import traceback
            traceback.print_exc()
            code = 99
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    code = os.waitstatus_to_exitcode(status)
    texts = []
    for fd, name in ((fd_out, name_out), (fd_err, name_err)):
        os.close(fd)
        with open(name, encoding="utf-8", errors="replace") as fh:
            texts.append(fh.read())
        os.unlink(name)
    out.append([code, *texts])
sys.stdout.write(json.dumps(out))
"""


@dataclass(frozen=True)
class CliRun:
    """What one CLI call did."""

    args: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str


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


def run_cli_many(cases: list[list[str]], timeout: float = 600.0) -> list[CliRun]:
    """Each ``args`` of ``cases`` as ``ident args...`` in its own forked process."""
    proc = subprocess.run(
        [sys.executable, "-c", _DRIVER],
        input=json.dumps(cases),
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"the CLI driver failed: {proc.stderr[-2000:]}")
    return [
        CliRun(tuple(args), code, out, err)
        for args, (code, out, err) in zip(cases, json.loads(proc.stdout), strict=True)
    ]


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
