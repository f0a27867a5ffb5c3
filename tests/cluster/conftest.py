"""Real Dask processes on loopback for the cluster tests: a ``dask scheduler`` and two
``dask worker`` processes (without a nanny, so a SIGKILL kills the worker itself), one set per
test package run, started in a folder of their own (not the repository: the workers get the
logs' absolute paths)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ident.ingest import write_log
from ident.robot import load_robot, planar3
from tests.conftest import REPO, SITE
from tests.estimation.conftest import make_log

distributed = pytest.importorskip("distributed")  # declared in the 'cluster' extra (dev has it)
N_WORKERS = 2


class DaskProcesses:
    """A scheduler and workers as subprocesses of the test.

    Parameters
    ----------
    folder : Path
        Their working directory, scheduler file and logs.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.scheduler_file = folder / "scheduler.json"
        path = os.pathsep.join([str(SITE), str(REPO)])  # the compile lock's hook, then ident
        self.env = {**os.environ, "PYTHONPATH": path, "PYTHONUNBUFFERED": "1"}
        self.scheduler: subprocess.Popen | None = None
        self.workers: dict[str, subprocess.Popen] = {}
        self._count = 0
        self._files: list = []
        self.address = ""

    def _spawn(self, name: str, module: str, *args: str) -> subprocess.Popen:
        out = open(self.folder / f"{name}.log", "ab")  # closed in stop()
        self._files.append(out)
        return subprocess.Popen(
            [sys.executable, "-m", module, *args], cwd=self.folder, env=self.env,
            stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip

    def start(self, timeout: float = 120.0) -> DaskProcesses:
        self.scheduler = self._spawn(
            "scheduler", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
            "--no-dashboard", "--scheduler-file", str(self.scheduler_file),
        )  # fmt: skip
        deadline = time.monotonic() + timeout
        while not self.scheduler_file.exists():
            if self.scheduler.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("scheduler did not start: " + self.log("scheduler"))
            time.sleep(0.1)
        self.address = json.loads(self.scheduler_file.read_text())["address"]
        for _ in range(N_WORKERS):
            self.add_worker()
        self.wait_for(N_WORKERS, timeout)
        return self

    def add_worker(self) -> str:
        self._count += 1
        name = f"w{self._count}"
        self.workers[name] = self._spawn(
            name, "distributed.cli.dask_worker", self.address, "--nthreads", "1", "--no-nanny",
            "--name", name, "--host", "127.0.0.1", "--no-dashboard", "--memory-limit", "0",
            "--death-timeout", "60", "--local-directory", str(self.folder / name),
        )  # fmt: skip
        return name

    def wait_for(self, n: int, timeout: float = 120.0) -> None:
        with distributed.Client(self.address, timeout=timeout) as client:
            client.wait_for_workers(n, timeout=timeout)

    def name_of(self, client, address: str) -> str:
        return client.scheduler_info(n_workers=-1)["workers"][address]["name"]

    def kill(self, name: str) -> None:
        """SIGKILL the worker ``name`` (no goodbye to the scheduler)."""
        process = self.workers.pop(name)
        process.send_signal(signal.SIGKILL)
        process.wait()

    def log(self, name: str) -> str:
        path = self.folder / f"{name}.log"
        return path.read_text()[-3000:] if path.exists() else ""

    def stop(self) -> None:
        # the workers first, while their scheduler still answers their goodbye (with the
        # scheduler gone too, each waits seconds for it), then the scheduler
        for group in (list(self.workers.values()), [self.scheduler]):
            group = [p for p in group if p is not None]
            for process in group:
                if process.poll() is None:
                    process.terminate()
            for process in group:
                try:
                    process.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
        for out in self._files:
            out.close()


@pytest.fixture(scope="package")
def dask_processes(tmp_path_factory):
    processes = DaskProcesses(tmp_path_factory.mktemp("dask"))
    try:
        yield processes.start()
    finally:
        processes.stop()


@pytest.fixture(scope="package")
def dask_client(dask_processes):
    with distributed.Client(dask_processes.address, timeout=60) as client:
        client.get_task_stream()  # installs the scheduler's task-stream plugin: what ran where
        yield client


@pytest.fixture
def two_workers(dask_processes, dask_client):
    """The cluster with its two workers (a test that killed one gets a new one afterwards)."""
    yield dask_processes
    while len(dask_processes.workers) < N_WORKERS:
        dask_processes.add_worker()
    dask_processes.wait_for(N_WORKERS)


def write_logs(robot, folder: Path, durations, suffix=".mcap", seed=0) -> list[Path]:
    """Noisy logs of ``robot`` (one excitation each), written as files; their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    k = len(robot.sensor.axes)
    for i, duration in enumerate(durations):
        log = make_log(robot, duration=duration, seed=seed + i,
                       wrench_noise=np.array([0.3, 0.3, 0.3, 0.01, 0.01, 0.01])[:k])  # fmt: skip
        path = folder / f"{robot.name}-{i}{suffix}"
        write_log(log, path)
        paths.append(path)
    return paths


def ran(client, start: float, prefix: str) -> list[dict]:
    """Task-stream records (key, worker, nbytes, ...) since ``start`` of keys ``prefix*``."""
    return [r for r in client.get_task_stream(start=start) if str(r["key"]).startswith(prefix)]


@pytest.fixture(scope="package")
def planar_logs(tmp_path_factory):
    """Five planar-arm logs (an odd count: the merge tree carries one up a level)."""
    return write_logs(planar3(), tmp_path_factory.mktemp("planar"), [3.0, 4.0, 2.5, 3.5, 3.0])


@pytest.fixture(scope="package")
def panda_logs(tmp_path_factory):
    """Four 7-DOF logs of 6 s at 1 kHz: about half a second of work per task on an idle core."""
    return write_logs(load_robot("panda"), tmp_path_factory.mktemp("panda"), [6.0] * 4, seed=10)
