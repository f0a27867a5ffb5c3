"""URDF parsing in a separate process, so that a crash of the parser cannot take the caller
down.

Pinocchio's URDF parser runs in C++ inside the calling process: input it cannot handle may
crash the process (a chain of about 4000 joints overflows its stack). The limits checked by
:func:`~ident.robot.urdf_check.check_urdf` keep such files away from it; for a server, where
one upload must never end the process, :func:`from_urdf_isolated` also runs the parse in a
worker process (``python -m ident.robot.isolated``, a fresh interpreter that shares nothing
with the caller). The worker is started on first use, reused between calls, and replaced when
it dies or overruns its time; it exits by itself when the caller goes away (its request pipe
closes).

The file is read and checked in the caller; the worker parses exactly the checked bytes and
returns the :class:`~ident.robot.parsed.ParsedUrdf` (plain lists and floats, pickled) over a
private pipe, of which the caller builds the :class:`~ident.robot.description.Robot`.
"""

from __future__ import annotations

import atexit
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from ident.errors import RobotError
from ident.limits import ReadLimits
from ident.robot.description import Robot, Sensor
from ident.robot.parsed import ParsedUrdf, robot_from_parsed
from ident.robot.urdf_check import check_urdf, read_urdf_bytes

PARSE_SECONDS = 20.0
"""Default time a parse may take, s (a URDF at ``max_joints`` = 256 takes about 0.2 s)."""
START_SECONDS = 120.0
"""Time the worker may take to start and import Pinocchio, s (about 1 s, more when loaded)."""
_HEADER = struct.Struct("<Q")


def _write_frame(fd: int, value: Any) -> None:
    data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view) :]


def _read_exactly(fd: int, size: int) -> bytes:
    parts, left = [], size
    while left:
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            raise EOFError
        parts.append(chunk)
        left -= len(chunk)
    return b"".join(parts)


def _read_frame(fd: int) -> Any:
    (size,) = _HEADER.unpack(_read_exactly(fd, _HEADER.size))
    return pickle.loads(_read_exactly(fd, size))  # only ever from our own worker


def _serve(requests: int, replies: int) -> None:
    """The worker's loop: parse requests until the request pipe closes."""
    from ident.robot.urdf import parse_urdf_bytes  # imports Pinocchio once, in the worker

    _write_frame(replies, ("ready", os.getpid()))
    while True:
        try:
            data, stem = _read_frame(requests)
        except EOFError:
            return
        try:
            reply = ("ok", parse_urdf_bytes(data, stem))
        except RobotError as exc:
            reply = ("error", str(exc))
        except Exception as exc:  # a parser failure must come back as a message
            reply = ("error", f"URDF file {stem!r}: {type(exc).__name__}: {str(exc)[:300]}")
        _write_frame(replies, reply)


def _signal_name(code: int | None) -> str:
    if code is None or code >= 0:
        return f"exit code {code}"
    try:
        return signal.Signals(-code).name
    except ValueError:
        return f"signal {-code}"


class UrdfWorker:
    """A reusable URDF parser process (thread-safe: one parse at a time)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._proc: subprocess.Popen | None = None
        self._send = self._receive = -1

    @property
    def pid(self) -> int | None:
        """The worker's process id (None when none is running)."""
        return self._proc.pid if self._proc is not None and self._proc.poll() is None else None

    def _start(self) -> None:
        request_r, request_w = os.pipe()
        reply_r, reply_w = os.pipe()
        root = str(Path(__file__).resolve().parents[2])  # where this ident package is imported from
        path = os.environ.get("PYTHONPATH")
        env = {**os.environ, "PYTHONPATH": root + (os.pathsep + path if path else "")}
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "ident.robot.isolated", str(request_r), str(reply_w)],
                pass_fds=(request_r, reply_w),
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        finally:
            os.close(request_r)
            os.close(reply_w)
        self._send, self._receive = request_w, reply_r
        if not self._wait(START_SECONDS):
            self._stop()
            raise RobotError(f"the URDF parser process did not start within {START_SECONDS} s")
        try:
            _read_frame(self._receive)
        except EOFError:
            raise RobotError(f"the URDF parser process failed to start ({self._stop()})") from None

    def _wait(self, timeout: float) -> bool:
        return bool(select.select([self._receive], [], [], timeout)[0])

    def _stop(self) -> str:
        """Stop the worker; what ended it (for messages)."""
        proc = self._proc
        for fd in (self._send, self._receive):
            if fd >= 0:
                os.close(fd)
        self._proc, self._send, self._receive = None, -1, -1
        if proc is None:
            return "not running"
        try:
            proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10.0)
        return _signal_name(proc.returncode)

    def parse(self, data: bytes, stem: str, timeout: float) -> ParsedUrdf:
        """:func:`ident.robot.urdf.parse_urdf_bytes` of checked bytes, in the worker."""
        where = repr(f"{stem}.urdf")
        with self._lock:
            if self._proc is None or self._proc.poll() is not None:
                self._stop()
                self._start()
            try:
                _write_frame(self._send, (data, stem))
            except OSError:
                raise RobotError(
                    f"URDF file {where}: the parser process is gone ({self._stop()})"
                ) from None
            if not self._wait(timeout):
                self._proc.kill()
                self._stop()
                raise RobotError(
                    f"URDF file {where}: parsing took longer than {timeout:g} s; the parser "
                    "was stopped"
                )
            try:
                status, value = _read_frame(self._receive)
            except EOFError:
                raise RobotError(
                    f"URDF file {where}: the URDF parser crashed on this file "
                    f"({self._stop()}); it was restarted, nothing else was affected"
                ) from None
        if status != "ok":
            raise RobotError(value)
        return value

    def close(self) -> None:
        """Stop the worker (a later parse starts a new one)."""
        with self._lock:
            self._stop()


_WORKER = UrdfWorker()
atexit.register(_WORKER.close)


def urdf_worker() -> UrdfWorker:
    """The process-wide worker of :func:`from_urdf_isolated`."""
    return _WORKER


def from_urdf_isolated(
    path: str | os.PathLike,
    *,
    sensor: Sensor | None = None,
    gravity=(0.0, 0.0, -9.81),
    name: str | None = None,
    limits: ReadLimits | None = None,
    strict_inertials: bool = False,
    timeout: float = PARSE_SECONDS,
    label: str | None = None,
) -> Robot:
    """:func:`ident.robot.urdf.from_urdf` with Pinocchio's parse in a worker process.

    Parameters
    ----------
    path, sensor, gravity, name, limits, strict_inertials
        As for :func:`~ident.robot.urdf.from_urdf`; the limits and the inertial checks run
        here, before the worker sees the file.
    timeout : float
        Seconds the parse may take; the worker is stopped (and replaced on the next call)
        when it takes longer.
    label : str, optional
        The file name messages use (default: the name of ``path``; a server passes the name
        the user gave, not its own temporary file's).

    Raises
    ------
    RobotError
        Everything :func:`~ident.robot.urdf.from_urdf` raises, and when the parser crashes
        or overruns ``timeout`` (the caller is unaffected either way).
    """
    path = Path(path)
    shown = Path(label or path.name)
    data = read_urdf_bytes(path, limits, repr(shown.name))
    check_urdf(data, repr(shown.name), limits, strict_inertials=strict_inertials)
    parsed = _WORKER.parse(data, shown.stem, timeout)
    return robot_from_parsed(parsed, sensor=sensor, gravity=gravity, name=name)


if __name__ == "__main__":  # the worker: python -m ident.robot.isolated REQUEST_FD REPLY_FD
    _serve(int(sys.argv[1]), int(sys.argv[2]))
