"""`ident identify --cluster` and `identify_on_cluster` on real scheduler and worker processes:
the single-process estimate, tasks seen by the scheduler, a worker killed mid-run, and the
bytes that come back per log."""

from __future__ import annotations

import re
import threading
import time
import uuid

import numpy as np
import pytest
from typer.testing import CliRunner

from ident.cli import app
from ident.errors import InputError, LogError
from ident.estimation import Estimate
from ident.identification import IdentifyConfig, identify, make_plan, summarize_log, validate
from ident.identification.distributed import connect, identify_on_cluster, validate_on_cluster
from ident.ingest import read_log
from ident.robot import load_robot, planar3
from tests.cluster.conftest import distributed, ran, write_logs

runner = CliRunner()


def _workers(client) -> set[str]:
    return set(client.scheduler_info(n_workers=-1)["workers"])


def test_the_cli_on_a_scheduler_gives_the_single_process_estimate(dask_client, planar_logs,
                                                                  tmp_path):  # fmt: skip
    start = time.time()
    out = tmp_path / "cluster.json"
    args = ["identify", *map(str, planar_logs), "--robot", "planar3", "--method", "wls",
            "--out", str(out), "--quiet"]  # fmt: skip
    result = runner.invoke(app, [*args, "--cluster", dask_client.scheduler.address])
    assert result.exit_code == 0, result.output
    robot = planar3()
    local = identify([read_log(p, robot=robot) for p in planar_logs], robot, method="wls")
    cluster = Estimate.from_json(out.read_text())
    # the issue asks for 1e-9 relative; the same merge tree on this machine's libraries gives
    # the same bits
    assert np.array_equal(cluster.values, local.values), cluster.values - local.values
    assert np.array_equal(cluster.std, local.std)
    assert cluster.data["n_samples_used"] == local.data["n_samples_used"]
    logs, merges = ran(dask_client, start, "ident-log-"), ran(dask_client, start, "ident-merge-")
    assert len(logs) == 5 and len(merges) == 4  # the scheduler ran them: no local fallback
    assert {r["worker"] for r in logs + merges} <= _workers(dask_client)
    assert all(r["status"] == "OK" for r in logs + merges)


def test_constrained_physical_fit_and_validation_on_the_cluster(dask_client, planar_logs):
    robot = planar3()
    config = IdentifyConfig(method="wls", physical=True, prior=robot.nominal)
    cluster = identify_on_cluster(planar_logs[:4], robot, config, client=dask_client)
    loaded = [read_log(p, robot=robot) for p in planar_logs]
    local = identify(loaded[:4], robot, config)
    assert cluster.method == "constrained"
    assert np.array_equal(cluster.values, local.values)
    assert np.array_equal(cluster.standard, local.standard)
    held_out = validate_on_cluster(cluster, robot, planar_logs[4], client=dask_client, name="h")
    expected = validate(local, robot, loaded[4], name="h")
    assert held_out.validation.prediction is None  # only the summary came back
    assert held_out.validation.summary == expected.validation.summary
    assert held_out.estimate.diagnostics["validation"] == expected.validation.summary


def test_cluster_errors_are_one_clear_line(dask_client, tmp_path):
    missing = tmp_path / "absent.mcap"
    with pytest.raises(LogError) as info:
        identify_on_cluster([missing], planar3(), client=dask_client, retries=0)
    assert re.fullmatch(rf"worker tcp://127\.0\.0\.1:\d+: {re.escape(str(missing))}: no such file",
                        str(info.value)), str(info.value)  # fmt: skip
    address = dask_client.scheduler.address
    start = time.time()
    result = runner.invoke(
        app,
        [
            "identify",
            str(missing),
            "--robot",
            "planar3",
            "--method",
            "rls",
            "--cluster",
            address,
            "--out",
            str(tmp_path / "x.json"),
        ],
    )
    assert result.exit_code == 1 and "error: method 'rls' is recursive" in result.output
    assert ran(dask_client, start, "ident-") == []  # refused before any task
    result = runner.invoke(app, ["identify", str(missing), "--robot", "planar3", "--cluster",
                                 "nowhere", "--out", str(tmp_path / "x.json")])  # fmt: skip
    assert result.exit_code == 1 and "error: a cluster is tcp://HOST:PORT" in result.output
    with pytest.raises(
        InputError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"
    ):
        with connect("tcp://127.0.0.1:9", timeout=1):
            pass


def test_a_worker_killed_mid_run_the_run_completes(two_workers, dask_client, panda_logs):
    robot = load_robot("panda")
    start = time.time()
    outcome: dict = {}

    def run() -> None:
        try:
            outcome["estimate"] = identify_on_cluster(panda_logs, robot, client=dask_client,
                                                      method="wls")  # fmt: skip
        except BaseException as exc:  # reported below
            outcome["error"] = exc

    thread = threading.Thread(target=run)
    thread.start()
    victim, key = None, None
    deadline = time.monotonic() + 60
    while victim is None and time.monotonic() < deadline:
        for address, keys in dask_client.processing().items():
            busy = [k for k in keys if str(k).startswith("ident-log-")]
            if busy:
                victim, key = address, busy[0]
                break
        time.sleep(0.05)
    assert victim is not None, "no log task started"
    two_workers.kill(two_workers.name_of(dask_client, victim))
    thread.join(timeout=180)
    assert "error" not in outcome, outcome.get("error")
    local = identify([read_log(p, robot=robot) for p in panda_logs], robot, method="wls")
    assert np.array_equal(outcome["estimate"].values, local.values)
    rerun = [r for r in ran(dask_client, start, "ident-log-") if r["key"] == key]
    assert rerun and all(r["worker"] != victim for r in rerun)  # done again on the other one


def test_bytes_back_per_log_do_not_grow_with_the_log(dask_client, tmp_path):
    """A log's summary is the (g, c+1, c+1) accumulation: 6 x 49 x 49 floats for the Panda."""
    robot = load_robot("panda")
    short, long = write_logs(robot, tmp_path, [2.0, 20.0], seed=3)
    plan = make_plan(robot, IdentifyConfig(method="wls"))
    sizes = {}
    for path in (short, long):
        log = read_log(path, robot=robot)
        summary = summarize_log(robot, plan, log)
        sizes[path] = (len(distributed.protocol.pickle.dumps(summary)), log.t.size)
    (small, n_short), (large, n_long) = sizes[short], sizes[long]
    floats = 6 * 49 * 49
    assert n_long > 9 * n_short and small == large  # 10x the samples, the same bytes
    assert floats * 8 < small < floats * 8 + 2000, small  # measured: 115,648 bytes
    start = time.time()
    identify_on_cluster([short, long], robot, client=dask_client, method="wls")
    moved = {r["key"]: r["nbytes"] for r in ran(dask_client, start, "ident-log-")}
    assert len(moved) == 2 and len(set(moved.values())) == 1, moved  # what the scheduler saw
    assert floats * 8 <= next(iter(moved.values())) < floats * 8 + 2000


def test_logs_by_url_on_a_cluster_and_in_the_cli(planar_logs, tmp_path):
    """memory:// is per process: a cluster of threads shares it (a process cluster would not)."""
    import fsspec

    robot = planar3()
    root = f"memory://ident-cluster-{uuid.uuid4().hex}"
    urls = []
    for path in planar_logs[:3]:
        urls.append(f"{root}/{path.name}")
        with fsspec.open(urls[-1], "wb") as fh:
            fh.write(path.read_bytes())
    local = identify([read_log(p, robot=robot) for p in planar_logs[:3]], robot, method="ols")
    try:
        with distributed.Client(processes=False, n_workers=2, threads_per_worker=1,
                                dashboard_address=":0") as client:  # fmt: skip
            by_url = identify_on_cluster(urls, robot, client=client, method="ols")
        assert np.array_equal(by_url.values, local.values)
        out = tmp_path / "url.json"
        args = ["identify", *urls, "--robot", "planar3", "--method", "ols", "--quiet"]
        result = runner.invoke(app, [*args, "--out", str(out)])
        assert result.exit_code == 0, result.output
        assert Estimate.from_json(out.read_text()).data["logs"] == urls
        assert np.array_equal(Estimate.from_json(out.read_text()).values, local.values)
    finally:
        fsspec.filesystem("memory").rm(root.removeprefix("memory://"), recursive=True)


def test_the_torque_models_selection_and_jackknife_run_on_the_cluster(dask_client, planar_logs):
    """The cross-validation and the block jackknife are map-reduce rounds of their own; the
    estimate, its choice and its std are the single-process ones."""
    from ident.identification import RowSpec

    start = time.time()
    robot = planar3()
    spec = RowSpec.parse(model="torque")
    cluster = identify_on_cluster(planar_logs, robot, client=dask_client, spec=spec)
    local = identify([read_log(p, robot=robot) for p in planar_logs], robot, spec=spec)
    assert cluster.diagnostics["selection"] == local.diagnostics["selection"]
    assert cluster.diagnostics["uncertainty"] == local.diagnostics["uncertainty"]
    assert cluster.options["friction"] == local.options["friction"]
    np.testing.assert_array_equal(cluster.values, local.values)
    np.testing.assert_array_equal(cluster.std, local.std)
    for prefix in ("ident-select-log-", "ident-blocks-log-", "ident-log-"):
        tasks = ran(dask_client, start, prefix)
        assert len(tasks) == len(planar_logs), prefix  # one task per log in each round
        assert {r["worker"] for r in tasks} <= _workers(dask_client)
