"""POST /logs with a zip of a rosbag2 folder (split MCAP, sqlite3): stored as a zip log, read
by the estimate worker to the same estimate as the single-file bag; unsafe archives get a 422
with a short message and nothing is stored."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from ident.limits import MiB
from ident_service.app import create_app
from ident_service.settings import Settings
from tests.ingest.rosbag2_helpers import (
    BUNDLED,
    bundled_messages,
    split_bag,
    write_bag,
    zip_folder,
    zip_members,
    zip_of_zeros,
)
from tests.service.waiting import wait


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    root = tmp_path_factory.mktemp("rosbag2-upload")
    events = bundled_messages()
    uploads = {
        "bundled": BUNDLED.read_bytes(),
        "split": zip_folder(split_bag(root / "split", events, "mcap"), "split"),
        "sqlite3": zip_folder(write_bag(root / "db", events, "sqlite3"), "db"),
    }
    with TestClient(create_app(Settings(data_dir=root / "data"))) as client:
        yield client, uploads


def test_zipped_bags_upload_and_estimate_like_the_single_file(env):
    client, uploads = env
    ids, estimates = {}, {}
    for name, data in uploads.items():
        filename = "planar3.mcap" if name == "bundled" else f"{name}.zip"
        r = client.post("/logs", files={"file": (filename, data)})
        assert r.status_code == 201, r.text
        body = r.json()
        assert body["format"] == ("mcap" if name == "bundled" else "zip")
        assert body["summary"]["log"]["samples"] == 6001
        assert body["summary"]["messages"] == 9002
        ids[name] = body["id"]
    summary = client.get(f"/logs/{ids['split']}").json()["summary"]
    assert summary["storage"] == "mcap" and len(summary["files"]) == 3
    assert all(f.startswith("split.zip/") for f in summary["files"])  # no server paths
    assert client.get(f"/logs/{ids['sqlite3']}").json()["summary"]["storage"] == "sqlite3"
    for name, log_id in ids.items():
        r = client.post(
            "/estimates",
            json={"log_ids": [log_id], "robot": "planar3", "method": "wls", "report": False},
        )
        assert r.status_code == 202, r.text
        job = wait(client, r.json()["id"])
        assert job["status"] == "done", job["error"]
        estimates[name] = np.array(job["estimate"]["values"])
    scale = np.abs(estimates["bundled"]).max()
    for name in ("split", "sqlite3"):
        assert np.abs(estimates[name] - estimates["bundled"]).max() <= 1e-12 * scale


@pytest.mark.parametrize(
    "name, data, expected",
    [
        ("slip", zip_members({"../../evil.mcap": b"x"}), "points outside the archive"),
        ("absolute", zip_members({"/etc/evil.mcap": b"x"}), "points outside the archive"),
        ("link", zip_members({"bag/l.mcap": b"/etc/passwd"}, 0o120777), "not a regular file"),
        ("members", zip_members({f"bag/{i}": b"" for i in range(1001)}), "max_archive_members"),
        ("bomb", zip_of_zeros(512 * MiB), "members claim 536870912 bytes uncompressed"),
        ("empty", zip_members({"bag/readme.txt": b"hello"}), "no rosbag2 bag in the archive"),
        ("broken", b"PK\x03\x04" + bytes(64), "not a readable zip archive"),
    ],
)
def test_unsafe_archives_get_a_short_422_and_nothing_is_stored(env, tmp_path, name, data, expected):
    client, _ = env
    before = client.get("/logs").json()["total"]
    r = client.post("/logs", files={"file": (f"{name}.zip", data)})
    assert r.status_code == 422, r.text
    assert expected in r.json()["detail"] and len(r.content) < 2000
    assert "/tmp" not in r.text and "ident-bag-" not in r.text
    assert client.get("/logs").json()["total"] == before
