"""Which server process owns a job or a temporary folder, and whether that process is gone.

An owner id names a process across hosts and PID namespaces (containers), and survives PID reuse:
``<host>_<pid namespace>_<pid>_<start time, ms>_<random token>``. On the same host and namespace,
liveness is checked directly (the PID exists and started at that time); elsewhere only the
owner's heartbeat can tell, and a heartbeat older than ``stale_after`` seconds means gone.

Examples
--------
>>> me = this_process()
>>> me.alive(), Owner.parse(me.id) == me
(True, True)
"""

from __future__ import annotations

import datetime as dt
import os
import re
import secrets
import socket
from dataclasses import dataclass
from functools import lru_cache

import psutil


def _pid_namespace() -> str:
    try:
        return re.sub(r"\D", "", os.readlink("/proc/self/ns/pid")) or "0"
    except OSError:
        return "0"


def _start_ms(pid: int) -> int | None:
    try:
        return int(psutil.Process(pid).create_time() * 1000)
    except (psutil.Error, OSError):
        return None


@dataclass(frozen=True)
class Owner:
    """One server process: host, PID namespace, PID, start time (ms since the epoch), token."""

    host: str
    namespace: str
    pid: int
    start_ms: int
    token: str

    @property
    def id(self) -> str:
        return f"{self.host}_{self.namespace}_{self.pid}_{self.start_ms}_{self.token}"

    @classmethod
    def parse(cls, text: str | None) -> Owner | None:
        """The owner of an id made by :attr:`id`; None for anything else."""
        parts = (text or "").split("_")
        if len(parts) != 5 or not all(p.isdigit() for p in parts[1:4]):
            return None
        return cls(parts[0], parts[1], int(parts[2]), int(parts[3]), parts[4])

    def is_local(self) -> bool:
        """Whether this process can see the owner's PID (same host and PID namespace)."""
        me = this_process()
        return (self.host, self.namespace) == (me.host, me.namespace)

    def alive(self) -> bool | None:
        """True or False for a local owner (PID reuse detected by start time); None otherwise."""
        if not self.is_local():
            return None
        started = _start_ms(self.pid)
        return started is not None and abs(started - self.start_ms) <= 10


@lru_cache(maxsize=1)
def this_process() -> Owner:
    """The owner id of the calling process (one per process)."""
    host = re.sub(r"[^A-Za-z0-9.-]", "-", socket.gethostname())[:64] or "host"
    pid = os.getpid()
    return Owner(host, _pid_namespace(), pid, _start_ms(pid) or 0, secrets.token_hex(4))


def owner_gone(
    owner_id: str | None,
    heartbeat_at: dt.datetime | None,
    *,
    stale_after: float,
    now: dt.datetime | None = None,
) -> bool:
    """Whether the process that owns something is gone (its work can be taken over).

    Parameters
    ----------
    owner_id : str or None
        None (a row of a service without owners) counts as gone.
    heartbeat_at : datetime or None
        The owner's last sign of life, UTC.
    stale_after : float
        Seconds after which a remote owner's silence means it is gone.
    """
    owner = Owner.parse(owner_id)
    if owner is None:
        return True
    alive = owner.alive()
    if alive is not None:
        return not alive
    if heartbeat_at is None:
        return True
    now = now or dt.datetime.now(dt.UTC)
    return (now - heartbeat_at).total_seconds() > stale_after
