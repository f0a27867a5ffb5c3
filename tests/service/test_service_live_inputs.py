"""Hostile uploads against a real ``ident serve`` (uvicorn) on loopback: every URDF and every
log bomb gets a 4xx with a short JSON message, the server's memory stays bounded, and it
answers the next request.

Before: a URDF chain of 4000 joints (or 10 000) killed the server process (SIGSEGV in
Pinocchio's parser, in-process); a 200 KB MCAP whose zstd chunk inflates to 6 GB took the
server to 6.4 GB before its 422; a 190 MB CSV header line took 59 s and 2.3 GB and came back
in a 199 MB error body. Zips of rosbag2 folders are new: their bombs are here too.
"""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest

from ident.limits import GiB, MiB
from ident.robot import datasets_dir
from tests.ingest import bombs
from tests.ingest.rosbag2_helpers import zip_members, zip_of_zeros
from tests.service.conftest import LiveServer

pytestmark = pytest.mark.slow
BOUND_MB = 500.0  # peak memory of the server (and its children) above its idle peak
BODY_BYTES = 2000  # an error body: a message quoting at most ~100 characters of the input


def tree_peak_mb(pid: int) -> float:
    """Sum of the peak RSS (VmHWM) of a process and of all its descendants, MiB."""
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            status = Path(f"/proc/{p}/status").read_text()
            children = [
                int(c)
                for task in Path(f"/proc/{p}/task").iterdir()
                for c in (task / "children").read_text().split()
            ]
        except (FileNotFoundError, ProcessLookupError):
            continue
        total += next(int(x.split()[1]) for x in status.splitlines() if x.startswith("VmHWM"))
        todo += children
    return total / 1024


def alive(server: LiveServer, client: httpx.Client) -> None:
    assert server.proc.poll() is None, "the server process died"
    assert client.get("/health").status_code == 200


def hostile_urdfs() -> dict[str, bytes]:
    rpr = (datasets_dir() / "robots" / "rpr.urdf").read_text()
    deep = "<robot name='d'>" + "<a>" * 200_000 + "</a>" * 200_000 + "</robot>"
    laughs = (
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "'
        + "a" * 100
        + '">'
        + "".join(f'<!ENTITY a{i} "{("&a;" if i == 0 else f"&a{i - 1};") * 10}">' for i in range(9))
        + ']><robot name="&a8;"><link name="b"/></robot>'
    )
    return {
        "chain-10000": bombs.chain_urdf(10_000).encode(),
        "chain-4000": bombs.chain_urdf(4000).encode(),
        "chain-3000": bombs.chain_urdf(3000).encode(),
        "chain-257": bombs.chain_urdf(257).encode(),
        "deep-200000": deep.encode(),
        "billion-laughs": laughs.encode(),
        "billion-laughs-utf16": laughs.replace(
            'version="1.0"?>', 'version="1.0" encoding="UTF-16"?>'
        ).encode("utf-16"),
        "9MiB-comment": (rpr + "<!--" + "x" * (9 * MiB) + "-->").encode(),
        "nan-mass": rpr.replace('<mass value="6"', '<mass value="nan"', 1).encode(),
        "negative-mass": rpr.replace('<mass value="6"', '<mass value="-2"', 1).encode(),
        "triangle": bombs.chain_urdf(2).replace('izz="0.002"', 'izz="0.5"', 1).encode(),
        "garbage": bytes(range(256)) * 64,
        "truncated": rpr[: len(rpr) // 2].encode(),
    }


def test_the_server_survives_every_urdf_and_answers_the_next_request(live_server_factory):
    server = live_server_factory().start()
    rpr = (datasets_dir() / "robots" / "rpr.urdf").read_bytes()
    with httpx.Client(base_url=server.url, timeout=120.0) as client:
        urdfs = hostile_urdfs()
        assert all(data != rpr for data in urdfs.values())
        for name, data in urdfs.items():
            r = client.post("/robots", files={"file": (f"{name}.urdf", data)})
            print(f"\nPOST /robots {name} ({len(data)} bytes): {r.status_code} {r.text[:150]}")
            assert 400 <= r.status_code < 500, (name, r.text)
            assert len(r.content) < BODY_BYTES and r.json()["detail"], name
            assert str(server.data_dir) not in r.text
            alive(server, client)
        # positive control: a real URDF after all of that
        r = client.post("/robots", files={"file": ("rpr.urdf", rpr)})
        assert r.status_code == 201, r.text
        assert client.get(f"/robots/{r.json()['id']}").json()["n_joints"] == 3


@pytest.fixture(scope="module")
def log_bombs(tmp_path_factory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("log-bombs")
    six_gb = bombs.zstd_zeros(6 * GiB)
    long_header = b"t" + b",column" * (190 * MiB // 7) + b"\n0,1\n"
    return {
        "zstd-6GiB-claims-1MiB": bombs.mcap_with_chunks(
            folder / "a.mcap", [bombs.chunk_record("zstd", six_gb, 1 * MiB)]
        ).read_bytes(),
        "zstd-6GiB-claims-6GiB": bombs.mcap_with_chunks(
            folder / "b.mcap", [bombs.chunk_record("zstd", six_gb, 6 * GiB)]
        ).read_bytes(),
        "lz4-2GiB-claims-1MiB": bombs.lying_lz4_bomb(folder / "c.mcap", 2 * GiB).read_bytes(),
        "zeros-32MiB": bombs.honest_zstd_bomb(folder / "d.mcap", 32 * MiB).read_bytes(),
        "valid-messages-40-chunks": bombs.valid_chunks_bomb(folder / "e.mcap", 40).read_bytes(),
        "csv-190MB-header": long_header,
        "zip-of-1GiB-zeros": zip_of_zeros(1 * GiB, level=1),  # 4.7 MB, twice as fast as level 6
        "zip-of-the-6GiB-mcap-bomb": zip_members(
            {"bag/bag_0.mcap": (folder / "a.mcap").read_bytes()}
        ),
        "zip-slip": zip_members({"../../evil.mcap": b"x"}),
    }


def test_log_bombs_get_a_short_4xx_with_bounded_server_memory(live_server_factory, log_bombs):
    server = live_server_factory().start()
    mcap = (datasets_dir() / "logs" / "planar3_excitation.mcap").read_bytes()
    with httpx.Client(base_url=server.url, timeout=120.0) as client:
        # warm up: one real upload, so that the readers' imports count in the idle peak
        assert client.post("/logs", files={"file": ("ok.mcap", mcap)}).status_code == 201
        idle = tree_peak_mb(server.proc.pid)
        for name, data in log_bombs.items():
            r = client.post("/logs", files={"file": (name, data)})
            peak = tree_peak_mb(server.proc.pid)
            print(
                f"\nPOST /logs {name} ({len(data)} bytes): {r.status_code} in "
                f"{r.elapsed.total_seconds():.1f} s, server peak {peak:.0f} MB = idle "
                f"{idle:.0f} + {peak - idle:.0f} MB: {r.text[:160]}"
            )
            assert r.status_code == 422, r.text
            assert len(r.content) < BODY_BYTES
            assert r.elapsed.total_seconds() < 30.0
            assert peak - idle < BOUND_MB
            alive(server, client)
        assert client.get("/logs").json()["total"] == 1  # nothing of the bombs was stored


def big_csv(path: Path, target_bytes: int) -> Path:
    """A planar3 log in the bundled CSV's columns, ``target_bytes`` long: full-precision
    random values (blocks of rows repeated under new times), as a logger writes them."""
    import numpy as np

    header = (datasets_dir() / "logs" / "planar3_excitation.csv").open().readline()
    rng = np.random.default_rng(0)
    block = [",".join(f"{v:.17g}" for v in row) for row in rng.normal(size=(10_000, 15))]
    with open(path, "w") as fh:
        fh.write(header)
        written, i = len(header), 0
        while written < target_bytes:
            line = f"{i * 1e-3:.6f},{block[i % len(block)]}\n"
            fh.write(line)
            written, i = written + len(line), i + 1
    return path


def own_peak_mb(pid: int) -> float:
    """The peak RSS (VmHWM) of one process, MiB."""
    status = Path(f"/proc/{pid}/status").read_text()
    return next(int(x.split()[1]) for x in status.splitlines() if x.startswith("VmHWM")) / 1024


def test_a_csv_near_the_upload_limit_costs_at_most_4x_its_size(live_server_factory, tmp_path):
    """A 180 MB CSV (the upload limit is 200 MiB) peaked at 4.1 GB in the server, 24x the file.
    The budget is 4x for a CSV, the Log included: the server's own peak above idle while it
    inspects and stores the upload, and the job's worker while it identifies on it (each
    against its own peak before)."""
    path = big_csv(tmp_path / "big.csv", 180_000_000)
    size_mb = path.stat().st_size / MiB
    server = live_server_factory().start()
    mcap = (datasets_dir() / "logs" / "planar3_excitation.mcap").read_bytes()
    with httpx.Client(base_url=server.url, timeout=600.0) as client:
        # warm up: a real upload and job, so the readers' imports count in the idle peaks
        log = client.post("/logs", files={"file": ("ok.mcap", mcap)}).json()
        job = client.post("/estimates", json={"log_ids": [log["id"]], "robot": "planar3"})
        from tests.service.waiting import wait

        assert wait(client, job.json()["id"])["status"] == "done"
        idle, tree_idle = own_peak_mb(server.proc.pid), tree_peak_mb(server.proc.pid)
        with path.open("rb") as fh:
            r = client.post("/logs", files={"file": ("big.csv", fh)})
        assert r.status_code == 201, r.text
        rows = r.json()["summary"]["rows"]
        assert rows == sum(1 for _ in path.open()) - 1
        upload = own_peak_mb(server.proc.pid) - idle
        tree_idle += upload  # the server's peak is in the tree's: the job's part is the rest
        body = {"log_ids": [r.json()["id"]], "robot": "planar3", "report": False}
        job = wait(client, client.post("/estimates", json=body).json()["id"], timeout=600)
        assert job["status"] == "done", job
        assert job["estimate"]["data"]["n_samples"] == rows
        tree = tree_peak_mb(server.proc.pid) - tree_idle
        print(f"\n{size_mb:.0f} MiB CSV: upload +{upload:.0f} MiB in the server "
              f"({upload / size_mb:.1f}x), job +{tree:.0f} MiB in the workers "
              f"({tree / size_mb:.1f}x)")  # fmt: skip
        assert upload < 4 * size_mb
        assert tree < 4 * size_mb
        assert upload > 0.5 * size_mb  # the measure sees the parse (the log is read whole)
        alive(server, client)


@pytest.mark.parametrize("joints, max_joints", [(256, None), (280, "300")])
def test_a_large_robot_is_parsed_outside_the_server(live_server_factory, joints, max_joints):
    """A 256-joint URDF (the default max_joints) was parsed again by Pinocchio in the server
    process on every first use (1.1 GB peak there); the upload's parse was isolated, the use
    was not. Now every parse runs in the isolated parser process. A URDF accepted under a
    raised IDENT_MAX_JOINTS was refused on use (parsed again under the default limits)."""
    env = {} if max_joints is None else {"IDENT_MAX_JOINTS": max_joints}
    server = live_server_factory(**env).start()
    urdf = bombs.chain_urdf(joints).encode()
    with httpx.Client(base_url=server.url, timeout=120.0) as client:
        r = client.post("/robots", files={"file": ("chain.urdf", urdf)}, data={"name": "chain"})
        assert r.status_code == 201, r.text
        robot_id = r.json()["id"]
        idle = own_peak_mb(server.proc.pid)
        got = client.get(f"/robots/{robot_id}")
        assert got.status_code == 200, got.text
        assert got.json()["n_joints"] == joints
        listed = client.get("/robots", params={"source": "uploaded"}).json()
        assert [x["n_joints"] for x in listed["items"]] == [joints]
        grown = own_peak_mb(server.proc.pid) - idle
        print(f"\n{joints}-joint URDF used: server peak +{grown:.0f} MiB")
        assert grown < 100, grown
        alive(server, client)
