"""Logs by URL (fsspec): the same Log as from the local file, clear errors otherwise."""

from __future__ import annotations

import re
import uuid

import fsspec
import numpy as np
import pytest

from ident.errors import LogError
from ident.ingest import read_log
from ident.ingest.urls import fetch, is_url
from ident.robot import datasets_dir, planar3

LOGS = datasets_dir() / "logs"


def _same(a, b) -> None:
    for name in ("t", "q", "dq", "ddq", "tau", "wrench"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert np.array_equal(x, y), name
    assert a.joint_names == b.joint_names and a.axes == b.axes and a.segments == b.segments


@pytest.fixture
def memory_url():
    """A ``memory://`` folder of this test, removed afterwards."""
    fs = fsspec.filesystem("memory")
    root = f"/ident-test-{uuid.uuid4().hex}"
    yield lambda name: f"memory://{root}/{name}"
    if fs.exists(root):
        fs.rm(root, recursive=True)


@pytest.mark.parametrize("name", ["planar3_excitation.mcap", "planar3_excitation.csv"])
def test_a_log_in_memory_reads_like_the_file(memory_url, name):
    url = memory_url(name)
    with fsspec.open(url, "wb") as fh:
        fh.write((LOGS / name).read_bytes())
    robot = planar3()
    by_url = read_log(url, robot=robot)
    _same(by_url, read_log(LOGS / name, robot=robot))
    assert by_url.metadata["source"] == url


def test_file_urls_are_streamed_from_the_local_path():
    path = LOGS / "planar3_excitation.mcap"
    assert fetch(path.as_uri()) == (str(path), ".mcap", None)
    _same(read_log(path.as_uri()), read_log(path))


def test_url_errors_name_the_url(memory_url):
    missing = memory_url("nowhere.mcap")
    with pytest.raises(LogError, match=f"^{re.escape(missing)}: no such file"):
        read_log(missing)
    big = memory_url("big.csv")
    with fsspec.open(big, "wb") as fh:
        fh.write((LOGS / "planar3_excitation.csv").read_bytes())
    with pytest.raises(LogError, match="more than the 1000 bytes"):
        read_log(big, max_url_bytes=1000)
    other = memory_url("log.txt")
    with fsspec.open(other, "wb") as fh:
        fh.write(b"t,q\n")
    with pytest.raises(LogError, match=r"unknown log format '\.txt'"):
        read_log(other)
    with pytest.raises(LogError, match="a folder"):
        read_log(memory_url(""))
    with pytest.raises(LogError, match="no filesystem"):
        read_log("nosuchprotocol://bucket/log.mcap")


def test_is_url():
    assert is_url("memory://x.mcap") and is_url("s3://bucket/key.csv")
    assert not is_url("logs/x.mcap") and not is_url("C:\\logs\\x.mcap") and not is_url(LOGS)
