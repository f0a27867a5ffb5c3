"""rosbag2 folders as ROS 2 writes them, read through their metadata.yaml: sqlite3 storage (via
rosbags), split MCAP bags (the fast path, file by file), zips of folders; each gives the same
log and the same estimate as the single-file bag they were written from.

The bags are written by ``rosbags.rosbag2.Writer`` with messages serialized by rosbags'
typestore, from the messages of the bundled log datasets/logs/planar3_excitation.mcap (decoded
with mcap-ros2-support, independently of our reader). Before, such folders were refused
("a rosbag2 folder must hold exactly one .mcap file").
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ident.errors import LogError
from ident.identification import IdentifyConfig, identify
from ident.ingest import inspect_file, read_log
from ident.ingest.rosbag2 import bag_folder, extract_bag, read_bag_streams
from ident.limits import MiB, ReadLimits
from ident.robot import planar3
from tests.cli_runs import run_cli_many
from tests.ingest.rosbag2_helpers import (
    BUNDLED,
    bundled_messages,
    split_bag,
    write_bag,
    zip_folder,
    zip_members,
    zip_of_zeros,
)


@pytest.fixture(scope="module")
def messages():
    return bundled_messages()


@pytest.fixture(scope="module")
def bags(tmp_path_factory, messages):
    root = tmp_path_factory.mktemp("bags")
    return {
        "single-mcap": write_bag(root / "single-mcap", messages, "mcap"),
        "sqlite3": write_bag(root / "sqlite3", messages, "sqlite3"),
        "split-mcap": split_bag(root / "split-mcap", messages, "mcap"),
        "split-sqlite3": split_bag(root / "split-sqlite3", messages, "sqlite3"),
    }


@pytest.fixture(scope="module")
def reference():
    """The bundled file's log and estimate."""
    log = read_log(BUNDLED, robot=planar3())
    return log, identify([log], planar3(), IdentifyConfig(method="wls"))


def test_the_bags_are_what_ros_2_writes(bags):
    assert bag_folder(bags["sqlite3"]).storage == "sqlite3"
    assert [f.suffix for f in bag_folder(bags["sqlite3"]).files] == [".db3"]
    split = bag_folder(bags["split-mcap"])
    assert split.storage == "mcap" and [f.name for f in split.files] == [
        "split-mcap_0.mcap",
        "split-mcap_1.mcap",
        "split-mcap_2.mcap",
    ]
    assert len(bag_folder(bags["split-sqlite3"]).files) == 3


@pytest.mark.parametrize("name", ["single-mcap", "sqlite3", "split-mcap", "split-sqlite3"])
def test_every_storage_gives_the_single_file_log_and_estimate(bags, reference, name):
    ref_log, ref_estimate = reference
    log = read_log(bags[name], robot=planar3())
    np.testing.assert_array_equal(log.t, ref_log.t)
    np.testing.assert_array_equal(log.q, ref_log.q)
    np.testing.assert_array_equal(log.dq, ref_log.dq)
    np.testing.assert_array_equal(log.wrench, ref_log.wrench)
    assert log.axes == ref_log.axes == ("fx", "fy", "tz")
    assert log.metadata["fast_path_messages"] == 9002  # every message took the fast CDR path
    assert log.metadata["format"] == "rosbag2"
    assert log.metadata["storage"] == ("sqlite3" if "sqlite3" in name else "mcap")
    estimate = identify([log], planar3(), IdentifyConfig(method="wls"))
    scale = np.abs(ref_estimate.values).max()
    assert np.abs(estimate.values - ref_estimate.values).max() <= 1e-12 * scale
    np.testing.assert_allclose(estimate.std, ref_estimate.std, rtol=1e-12, atol=0)


def test_log_times_and_the_topics_of_a_split_bag(bags, reference):
    js, ws, meta = read_bag_streams(bags["split-mcap"], time_source="log")
    assert js.t.size == 6001 and ws.t.size == 3001 and np.all(np.diff(js.t) > 0)
    assert "joint_channels_merged" not in meta  # the three files' channels are one channel
    summary = inspect_file(bags["split-mcap"])
    assert summary["format"] == "rosbag2" and summary["storage"] == "mcap"
    assert len(summary["files"]) == 3 and summary["messages"] == 9002
    assert summary["joint_topics"] == ["/joint_states"]
    assert summary["wrench_topics"] == ["/base_wrench"]
    db = inspect_file(bags["sqlite3"])
    assert db["storage"] == "sqlite3" and db["messages"] == 9002
    rates = {t["topic"]: round(t["rate_hz"]) for t in db["topics"]}
    assert rates == {"/joint_states": 1000, "/base_wrench": 500}


def test_a_zip_of_a_folder_reads_like_the_folder(bags, reference, tmp_path):
    for name in ("split-mcap", "sqlite3"):
        archive = tmp_path / f"{name}.zip"
        archive.write_bytes(zip_folder(bags[name], name))
        log = read_log(archive, robot=planar3())
        np.testing.assert_array_equal(log.q, reference[0].q)
        assert inspect_file(archive)["messages"] == 9002
        assert log.metadata["source"] == str(archive)


def test_the_cli_reads_folders_and_zips(bags, reference, tmp_path):
    archive = tmp_path / "bag.zip"
    shutil.make_archive(str(archive.with_suffix("")), "zip", bags["split-sqlite3"])
    cases = [
        [
            "identify",
            str(bags["split-mcap"]),
            "--robot",
            "planar3",
            "--method",
            "wls",
            "--out",
            str(tmp_path / "split.json"),
            "--quiet",
        ],
        [
            "identify",
            str(archive),
            "--robot",
            "planar3",
            "--method",
            "wls",
            "--out",
            str(tmp_path / "zip.json"),
            "--quiet",
        ],
        ["inspect", str(bags["sqlite3"]), "--json"],
        ["inspect", str(bags["split-mcap"])],
    ]
    runs = run_cli_many(cases)
    for run in runs:
        assert run.returncode == 0, run.stderr
    ref = reference[1].values
    for out in ("split.json", "zip.json"):
        values = np.array(json.loads((tmp_path / out).read_text())["values"])
        assert np.abs(values - ref).max() <= 1e-12 * np.abs(ref).max()
    assert json.loads(runs[2].stdout)["storage"] == "sqlite3"
    assert "rosbag2 (mcap storage, 3 files)" in " ".join(runs[3].stdout.split())  # unwrapped


# -- bad folders ---------------------------------------------------------------------------------


def edited_copy(bag: Path, tmp_path: Path, edit) -> Path:
    from ruamel.yaml import YAML

    copy = tmp_path / bag.name
    shutil.copytree(bag, copy)
    yaml = YAML(typ="safe")
    document = yaml.load((copy / "metadata.yaml").read_text())
    edit(document["rosbag2_bagfile_information"])
    with open(copy / "metadata.yaml", "w") as fh:
        YAML().dump(document, fh)
    return copy


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda i: i.update(storage_identifier="foo"), "storage_identifier 'foo' is not read"),
        (lambda i: i["relative_file_paths"].append("split-mcap_9.mcap"), "no such file"),
        (lambda i: i.update(relative_file_paths=["../../../etc/passwd"]), "passwd: no such file"),
        (lambda i: i.update(relative_file_paths=[]), "lists no storage files"),
        (
            lambda i: i["relative_file_paths"].append(i["relative_file_paths"][0]),
            "lists a storage file twice",
        ),
        (
            lambda i: i.update(compression_mode="FILE", compression_format="zstd"),
            "the bag is compressed",
        ),
        (lambda i: i.update(relative_file_paths=["x"] * 2000), "max_bag_files"),
    ],
)
def test_bad_metadata_is_a_clear_error(bags, tmp_path, edit, expected):
    bag = edited_copy(bags["split-mcap"], tmp_path, edit)
    with pytest.raises(LogError, match=expected):
        read_log(bag)


def test_yaml_aliases_in_metadata_are_refused_before_the_document_is_built(bags, tmp_path):
    """A few hundred bytes of nested aliases describe 10^9 scalars: refused while scanning."""
    import time

    copy = tmp_path / "aliases"
    shutil.copytree(bags["split-mcap"], copy)
    text = (copy / "metadata.yaml").read_text()
    bomb = "x: &a0 [" + ", ".join(["aaaaaaaaaa"] * 10) + "]\n" + "".join(
        f"x{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]\n" for i in range(1, 10)
    )  # fmt: skip
    (copy / "metadata.yaml").write_text(bomb + text)
    start = time.perf_counter()
    with pytest.raises(LogError, match=r"metadata.yaml uses a YAML alias \(\*a0\)"):
        read_log(copy)
    assert time.perf_counter() - start < 5  # linear in the file's few hundred bytes
    # positive control: the same file without the bomb is read
    (copy / "metadata.yaml").write_text(text)
    assert read_log(copy).t.size > 0


def test_folders_without_metadata(bags, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(next(bags["single-mcap"].glob("*.mcap")), bare / "x.mcap")
    assert read_log(bare).n_samples == 6001  # one .mcap file: read as before
    shutil.copy(bare / "x.mcap", bare / "y.mcap")
    with pytest.raises(LogError, match=r"no metadata.yaml, and not exactly one \.mcap"):
        read_log(bare)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "metadata.yaml").write_text("a: [unclosed")
    with pytest.raises(LogError, match=r"not a readable metadata\.yaml"):
        read_log(tmp_path / "junk")
    (tmp_path / "junk" / "metadata.yaml").write_text("just: text")
    with pytest.raises(LogError, match="no 'rosbag2_bagfile_information'"):
        inspect_file(tmp_path / "junk")


# -- zip archives ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "members, mode, expected",
    [
        ({"../evil.mcap": b"x"}, None, "points outside the archive"),
        ({"/evil.mcap": b"x"}, None, "points outside the archive"),  # absolute
        ({"bag/../../evil.mcap": b"x"}, None, "points outside the archive"),
        ({"C:\\evil.mcap": b"x"}, None, "points outside the archive"),
        ({"bag/link.mcap": b"/etc/passwd"}, 0o120777, "not a regular file"),
        ({f"bag/f{i}": b"" for i in range(1001)}, None, "max_archive_members"),
        ({"bag/a.mcap": b"x", "bag/A.MCAP": b"y"}, None, "appears twice"),
        ({"bag/readme.txt": b"hello"}, None, "no rosbag2 bag in the archive"),
    ],
)
def test_unsafe_archives_are_refused_and_nothing_leaves_the_target(
    tmp_path, members, mode, expected
):
    archive = tmp_path / "a.zip"
    archive.write_bytes(zip_members(members, mode))
    target = tmp_path / "target"
    target.mkdir()
    with pytest.raises(LogError, match=expected):
        extract_bag(archive, target)
    assert not (tmp_path / "evil.mcap").exists()
    with pytest.raises(LogError, match=expected):
        read_log(archive)


def test_a_zip_bomb_is_refused_before_extracting(tmp_path):
    archive = tmp_path / "bomb.zip"
    archive.write_bytes(zip_of_zeros(256 * MiB))  # about 250 KB deflated
    target = tmp_path / "target"
    target.mkdir()
    with pytest.raises(LogError, match="members claim 268435456 bytes uncompressed"):
        extract_bag(archive, target)
    assert not any(target.rglob("*"))  # nothing was written
    # positive control: allowed by a large ratio, it extracts (and then is no MCAP file)
    extract_bag(archive, target, ReadLimits(max_compression_ratio=1e5))
    assert (target / "bag" / "bag_0.mcap").stat().st_size == 256 * MiB


def test_not_a_zip(tmp_path):
    fake = tmp_path / "fake.zip"
    fake.write_bytes(b"PK\x03\x04" + bytes(100))
    with pytest.raises(LogError, match="not a readable zip archive"):
        read_log(fake)
