"""Storage: content-addressed atomic files, settings from the environment, restart behaviour."""

from __future__ import annotations

import hashlib
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor

import pytest
from fastapi.testclient import TestClient

from ident_service.app import create_app
from ident_service.settings import Settings, get_settings
from ident_service.storage import BlobStore, JobRow, Storage, UploadTooLarge


def test_blobs_are_content_addressed_and_deduplicated(tmp_path):
    store = BlobStore(tmp_path / "blobs")
    data = b"t,q1\n0,1\n"
    sha, path = store.put_bytes(data, ".csv")
    assert sha == hashlib.sha256(data).hexdigest()
    assert path == tmp_path / "blobs" / sha[:2] / f"{sha}.csv" and path.read_bytes() == data
    sha2, path2 = store.put_bytes(data, ".csv")
    assert (sha2, path2) == (sha, path)
    assert list(store.tmp.iterdir()) == []


def test_stage_streams_chunks_and_enforces_the_limit(tmp_path):
    store = BlobStore(tmp_path / "blobs")
    staged = store.stage([b"a" * 1000, b"b" * 1000], limit=2000)
    assert staged.size == 2000 and staged.head[:3] == b"aaa"
    with pytest.raises(UploadTooLarge):
        store.stage(iter([b"a" * 1500, b"b" * 1500]), limit=2000)
    assert [p for p in store.tmp.iterdir() if p != staged.path] == []  # the partial file is gone


def test_stored_names_never_come_from_users(tmp_path):
    store = BlobStore(tmp_path / "blobs")
    for bad in ("../../etc/passwd", "a" * 64 + "/../x", "A" * 64):
        with pytest.raises(ValueError):
            store.path(bad, ".csv")
    with pytest.raises(ValueError):
        store.path("a" * 64, ".sh")


def test_a_crash_mid_write_leaves_no_partial_file(tmp_path):
    store = BlobStore(tmp_path / "blobs")

    def chunks():
        yield b"x" * 100
        raise OSError("disk unplugged")

    with pytest.raises(OSError):
        store.stage(chunks())
    assert list(store.tmp.iterdir()) == [] and list(store.root.rglob("*.csv")) == []
    (store.tmp / "upload-leftover.part").write_bytes(b"half")  # a hard crash leaves this
    assert store.clean_tmp() == 1


def test_settings_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("IDENT_DATA_DIR", str(tmp_path / "d"))
    monkeypatch.setenv("IDENT_API_KEY", "s3cret")
    monkeypatch.setenv("IDENT_MAX_UPLOAD_MB", "3.5")
    s = Settings()
    assert s.data_dir == tmp_path / "d" and s.api_key.get_secret_value() == "s3cret"
    assert s.max_upload_bytes == int(3.5 * 1024 * 1024)
    assert s.resolved_database_url == f"sqlite:///{(tmp_path / 'd' / 'ident.sqlite3').as_posix()}"
    assert "s3cret" not in repr(s)
    monkeypatch.setenv("IDENT_API_KEY", "")
    assert Settings().api_key is None
    monkeypatch.setenv("IDENT_DATABASE_URL", f"sqlite:///{tmp_path}/other.db")
    assert Settings().resolved_database_url.endswith("other.db")
    get_settings.cache_clear()
    assert get_settings() is get_settings()
    get_settings.cache_clear()


def test_get_settings_is_overridable(tmp_path):
    app = create_app(Settings(data_dir=tmp_path / "a", max_upload_mb=1))
    app.dependency_overrides[get_settings] = lambda: Settings(
        data_dir=tmp_path / "a", max_upload_mb=0.001
    )
    with TestClient(app) as c:
        r = c.post("/logs", files={"file": ("x.csv", b"t,q\n" + b"0,1\n" * 1000)})
    assert r.status_code == 413  # the override's 1 kB limit applies, not the app's 1 MB


def test_database_url_selects_another_database(tmp_path):
    url = f"sqlite:///{tmp_path / 'elsewhere.sqlite3'}"
    with TestClient(create_app(Settings(data_dir=tmp_path / "data", database_url=url))) as c:
        assert c.get("/health").status_code == 200
    assert (tmp_path / "elsewhere.sqlite3").exists()
    assert not (tmp_path / "data" / "ident.sqlite3").exists()


def test_jobs_left_running_are_marked_interrupted_on_start(tmp_path):
    settings = Settings(data_dir=tmp_path / "data")
    storage = Storage(settings.data_dir, settings.resolved_database_url)
    with storage.session() as s:
        s.add(JobRow(id="est-00000000000000aa", status="running", request={"robot": "planar3"}))
        s.add(JobRow(id="est-00000000000000bb", status="queued", request={"robot": "planar3"}))
        s.add(JobRow(id="est-00000000000000cc", status="done", request={}, result={"x": 1}))
    storage.close()  # the previous process "crashed" here
    with TestClient(create_app(settings)) as c:
        jobs = {j["id"]: j for j in c.get("/estimates").json()["items"]}
        assert jobs["est-00000000000000aa"]["status"] == "interrupted"
        assert "rerun" in jobs["est-00000000000000aa"]["error"]
        assert jobs["est-00000000000000bb"]["status"] == "interrupted"
        assert jobs["est-00000000000000cc"]["status"] == "done"
        assert jobs["est-00000000000000cc"]["estimate"] == {"x": 1}
        r = c.post("/estimates/est-00000000000000cc/rerun")
        assert r.status_code == 409
        assert "only interrupted, failed or cancelled" in r.json()["detail"]


def test_sqlite_runs_in_wal_mode(tmp_path):
    storage = Storage(tmp_path, f"sqlite:///{tmp_path / 'x.sqlite3'}")
    with storage.engine.connect() as conn:
        mode = conn.exec_driver_sql("PRAGMA journal_mode").scalar()
    assert mode == "wal"
    assert os.path.exists(tmp_path / "blobs") and os.path.exists(tmp_path / "jobs")


def test_temporary_files_of_a_served_app_live_in_its_data_folder(tmp_path):
    """Under ``ident serve`` (``app.state.owns_process``) the process's temporary files (a
    zipped bag extracted while it is read) go to the data folder's ``tmp/<owner>``, which the
    next start-up removes when the owner is gone: a kill -9 leaves nothing in /tmp. Worker
    processes get the same folder (init_worker). An app in a test process leaves it alone."""
    import tempfile

    from ident_service.owner import Owner, this_process
    from ident_service.worker_process import init_worker

    before = tempfile.gettempdir()
    app = create_app(Settings(data_dir=tmp_path / "data"))
    with TestClient(app):
        assert tempfile.gettempdir() == before  # not a served app: the process's own
    app = create_app(Settings(data_dir=tmp_path / "data"))
    app.state.owns_process = True  # what ident_service.server.serve says
    with TestClient(app):
        scratch = app.state.storage.blobs.tmp
        assert scratch.parent == tmp_path / "data" / "tmp" and scratch.name == this_process().id
        assert tempfile.gettempdir() == str(scratch)
        with tempfile.TemporaryDirectory(prefix="ident-bag-") as extracted:
            assert os.path.dirname(extracted) == str(scratch)
    assert tempfile.gettempdir() == before
    # a dead server's extracted bag is removed at the next start-up; so is a folder in its own
    me = this_process()
    dead = Owner(me.host, me.namespace, me.pid, me.start_ms - 60_000, "dead").id
    left = tmp_path / "data" / "tmp" / dead / "ident-bag-x" / "bag"
    left.mkdir(parents=True)
    (left / "metadata.yaml").write_text("rosbag2_bagfile_information: {}")
    own = scratch / "ident-bag-y"
    own.mkdir(parents=True)
    (own / "bag.mcap").write_bytes(b"x")
    store = BlobStore(tmp_path / "data" / "blobs", owner=me.id)
    assert store.clean_tmp() == 2
    assert not (tmp_path / "data" / "tmp" / dead).exists() and list(scratch.iterdir()) == []
    # a worker process, started as the job runner starts it: its tempfile folder is the server's
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, context, init_worker, (os.getpid(), str(scratch))) as pool:
        assert pool.submit(tempfile.gettempdir).result(timeout=120) == str(scratch)
