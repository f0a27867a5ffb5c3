"""POST/GET /logs: CSV and MCAP uploads, garbage, oversized files, unknown ids."""

from __future__ import annotations

import hashlib

import pytest

from tests.service.logdata import write_exciting_log


@pytest.fixture(scope="module")
def sample_logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    return {
        "csv": write_exciting_log(folder / "run.csv", duration=1.0),
        "mcap": write_exciting_log(folder / "run.mcap", duration=1.0),
    }


def stored_files(settings):
    return sorted(p.name for p in (settings.data_dir / "blobs").rglob("*") if p.is_file())


@pytest.mark.parametrize("fmt", ["csv", "mcap"])
def test_upload_returns_id_and_inspect_summary(client, settings, sample_logs, fmt):
    data = sample_logs[fmt].read_bytes()
    r = client.post("/logs", files={"file": (f"../../secret/run.{fmt}", data)})
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["format"] == fmt and body["size"] == len(data)
    assert body["sha256"] == hashlib.sha256(data).hexdigest()
    assert body["filename"] == f"run.{fmt}"  # base name only, for display
    summary = body["summary"]
    assert summary["format"] == fmt and summary["duration_s"] == pytest.approx(0.999)
    assert str(settings.data_dir) not in r.text  # no server path leaks
    assert stored_files(settings) == [f"{body['sha256']}.{fmt}"]
    assert client.get(f"/logs/{body['id']}").json() == body
    listing = client.get("/logs").json()
    assert listing["total"] == 1 and listing["items"][0]["id"] == body["id"]


def test_same_bytes_twice_is_the_same_log(client, sample_logs):
    data = sample_logs["csv"].read_bytes()
    first = client.post("/logs", files={"file": ("a.csv", data)})
    second = client.post("/logs", files={"file": ("b.csv", data)})
    assert first.status_code == 201 and second.status_code == 200
    assert first.json()["id"] == second.json()["id"]
    assert client.get("/logs").json()["total"] == 1


def test_listing_paginates(client, sample_logs):
    ids = []
    for i in range(3):
        data = sample_logs["csv"].read_bytes() + f"{9 + i},0,0,0,0,0,0,0,0,0,0,0,0\n".encode()
        ids.append(client.post("/logs", files={"file": ("x.csv", data)}).json()["id"])
    page = client.get("/logs", params={"limit": 2, "offset": 1}).json()
    assert page["total"] == 3 and len(page["items"]) == 2
    assert client.get("/logs", params={"limit": 0}).status_code == 422


GARBAGE = [
    (b"", 415, "empty"),
    (b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4, 415, "not UTF-8 text"),
    (b"just one line of prose without separators\n", 415, "no column separator"),
    (b"a,b,c\n1,2,3\n", 422, None),
    (b"t,q_joint1,dq_joint1,fx\n0,1,2,nan\n0.001,1,2,3\n", 422, None),
    (b"\x89MCAP0\r\n" + b"\x00" * 200, 422, None),
]


@pytest.mark.parametrize(("content", "status", "message"), GARBAGE)
def test_garbage_is_refused_and_nothing_is_stored(
    client, settings, sample_logs, content, status, message
):
    good = client.post(
        "/logs", files={"file": ("good.csv", sample_logs["csv"].read_bytes())}
    ).json()
    before = stored_files(settings)
    r = client.post("/logs", files={"file": ("bad.csv", content)})
    assert r.status_code == status, r.text
    body = r.json()
    assert body["detail"] and body["error"]
    if message:
        assert message in body["detail"]
    assert str(settings.data_dir) not in body["detail"]
    assert stored_files(settings) == before
    assert [p for p in (settings.data_dir / "tmp").rglob("*") if p.is_file()] == []
    assert client.get("/logs").json()["total"] == 1
    assert client.get(f"/logs/{good['id']}").json() == good  # what was stored is intact


def test_truncated_mcap_is_refused(client, sample_logs):
    data = sample_logs["mcap"].read_bytes()
    r = client.post("/logs", files={"file": ("cut.mcap", data[: len(data) // 2])})
    assert r.status_code == 422 and r.json()["error"] == "LogError"
    assert "cut.mcap" in r.json()["detail"] or "MCAP" in r.json()["detail"].upper()


def test_oversized_upload_is_413_and_stores_nothing(client, settings):
    big = b"t,q1\n" + b"0.0,1.0\n" * (300 * 1024)  # 2.4 MB > the 2 MiB limit of the fixture
    r = client.post("/logs", files={"file": ("big.csv", big)})
    assert r.status_code == 413
    assert "upload limit" in r.json()["detail"]
    assert (
        stored_files(settings) == []
        and [p for p in (settings.data_dir / "tmp").rglob("*") if p.is_file()] == []
    )


def test_oversized_upload_without_content_length_is_413(client, settings):
    def body():
        yield b'--b\r\nContent-Disposition: form-data; name="file"; filename="x.csv"\r\n\r\n'
        for _ in range(40):
            yield b"0.0,1.0\n" * 10_000
        yield b"\r\n--b--\r\n"

    r = client.post(
        "/logs", content=body(), headers={"content-type": "multipart/form-data; boundary=b"}
    )
    assert r.status_code == 413
    assert stored_files(settings) == []


@pytest.mark.parametrize("log_id", ["log-0123456789abcdef", "log-ffffffffffffffff"])
def test_unknown_log_is_404(client, log_id):
    r = client.get(f"/logs/{log_id}")
    assert r.status_code == 404 and "no log" in r.json()["detail"]


# (a literal ".." is resolved by the HTTP client before it is sent: /logs/.. is GET /, the page)
@pytest.mark.parametrize("log_id", ["...", "%2e%2e", "log-XYZ", "%2e%2e%2fetc", "a" * 300])
def test_malformed_log_ids_never_reach_storage(client, log_id):
    assert client.get(f"/logs/{log_id}").status_code in (404, 422)


def test_missing_file_field_is_422(client):
    r = client.post("/logs", data={"other": "x"})
    assert r.status_code == 422


@pytest.mark.parametrize(
    ("names", "metadata", "says"),
    [
        (lambda i: [f"j{k}" for k in range(1100)], (), "1100 joint names, more than 1024"),
        (lambda i: ["a", "x" * 300], (), "joint name of 300 bytes, longer than 256"),
        (lambda i: ["a"], [("big", {"v": "x" * 1_100_000})], "(max_metadata_bytes)"),
    ],
    ids=["names", "a long name", "metadata"],
)
def test_names_and_metadata_past_the_read_limits_are_422_and_nothing_is_stored(
    client, settings, tmp_path, names, metadata, says
):
    """What the listings would echo whole: refused on upload, under the library's limits."""
    from tests.ingest.ingest_helpers import write_cdr_bag

    before = stored_files(settings)
    path = write_cdr_bag(tmp_path / "wide.mcap", names, metadata=metadata)
    r = client.post("/logs", files={"file": ("wide.mcap", path.read_bytes())})
    assert r.status_code == 422 and r.json()["error"] == "LogError", r.text
    assert says in r.json()["detail"]
    assert stored_files(settings) == before
    ok = write_cdr_bag(tmp_path / "ok.mcap", lambda i: ["a", "b"], metadata=[("site", {"a": "1"})])
    r = client.post("/logs", files={"file": ("ok.mcap", ok.read_bytes())})
    assert r.status_code == 201, r.text
    assert r.json()["summary"]["metadata"]["site"] == {"a": "1"}
