"""The user's cache of parsed URDFs and base parameters (``ident.diskcache``).

A cached robot must be the robot Pinocchio's parse gives, to the last bit, read without
importing Pinocchio; the cache must follow the file's bytes, be off with ``IDENT_NO_CACHE``,
ignore damaged entries and never let a reader see half an entry.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading

import numpy as np
import pytest

from ident import diskcache
from ident.baseparams import base_parameters
from ident.identification.basecache import cached_base_parameters
from ident.robot import Sensor, datasets_dir, load_robot
from ident.robot.parsed import fingerprint
from ident.robot.urdf import from_urdf
from tests.conftest import REPO

STEMS = ("panda", "puma560", "rpr", "ur5", "planar3")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv(diskcache.ENV_DIR, str(folder))
    monkeypatch.delenv(diskcache.ENV_OFF, raising=False)
    return folder


def _entries(folder, kind):
    return sorted((folder / kind).glob("*.json")) if (folder / kind).is_dir() else []


def _same_robot(a, b) -> None:
    assert fingerprint(a) == fingerprint(b)
    assert a.name == b.name and a.link_names == b.link_names and a.joint_names == b.joint_names
    np.testing.assert_array_equal(a.nominal, b.nominal)
    for ja, jb in zip(a.joints, b.joints, strict=True):
        for field in ("rotation", "translation", "axis"):
            np.testing.assert_array_equal(getattr(ja, field), getattr(jb, field))
        assert (ja.kind, ja.parent, ja.lower, ja.upper, ja.velocity, ja.effort) == (
            jb.kind, jb.parent, jb.lower, jb.upper, jb.velocity, jb.effort,
        )  # fmt: skip


@pytest.mark.parametrize("stem", STEMS)
def test_cached_robot_is_the_parsed_robot_bit_for_bit(cache, stem):
    path = datasets_dir() / "robots" / f"{stem}.urdf"
    first = load_robot(path)  # parsed, stored
    assert len(_entries(cache, "urdf")) == 1
    second = load_robot(path)  # from the entry
    reference = from_urdf(path)
    _same_robot(first, reference)
    _same_robot(second, reference)
    sensor = Sensor(axes=("fx", "fy", "tz"))
    assert load_robot(path, sensor=sensor).sensor.axes == ("fx", "fy", "tz")


def test_a_cached_urdf_is_read_without_pinocchio(cache, tmp_path):
    code = (
        "import sys\nfrom ident.robot import load_robot\n"
        "robot = load_robot('panda')\nprint(robot.n_joints, 'pinocchio' in sys.modules)\n"
    )

    def run() -> str:
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              cwd=REPO, check=True).stdout.split()  # fmt: skip

    assert run() == ["7", "True"]  # parsed by Pinocchio, stored
    assert run() == ["7", "False"]  # from the cache


def test_the_key_follows_the_bytes_and_the_version(cache, tmp_path, monkeypatch):
    path = tmp_path / "panda.urdf"
    shutil.copy(datasets_dir() / "robots" / "panda.urdf", path)
    assert load_robot(path).nominal[0] == from_urdf(path).nominal[0]
    text = path.read_text()
    assert text.count('<mass value="4.970684"') == 1  # panda_link1, the first moving link
    path.write_text(text.replace('<mass value="4.970684"', '<mass value="9.25"'))
    assert load_robot(path).nominal[0] == 9.25
    assert len(_entries(cache, "urdf")) == 2
    before = diskcache.key("urdf", path.read_bytes())
    monkeypatch.setattr(diskcache, "__version__", "0.0.0-other")
    assert diskcache.key("urdf", path.read_bytes()) != before
    load_robot(path)
    assert len(_entries(cache, "urdf")) == 3  # another version of ident: another entry


def test_no_cache_writes_nothing(cache, monkeypatch):
    monkeypatch.setenv(diskcache.ENV_OFF, "1")
    robot = load_robot("panda")
    cached_base_parameters(robot, "wrench", known={})
    assert not cache.exists()
    monkeypatch.setenv(diskcache.ENV_OFF, "0")  # "0" and "" mean on
    load_robot("panda")
    assert len(_entries(cache, "urdf")) == 1


def test_default_folder_is_under_the_user_cache(monkeypatch, tmp_path):
    monkeypatch.delenv(diskcache.ENV_DIR, raising=False)
    monkeypatch.delenv(diskcache.ENV_OFF, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert diskcache.folder() == tmp_path / "xdg" / "ident"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert diskcache.folder() == tmp_path / "home" / ".cache" / "ident"


@pytest.mark.parametrize(
    "damage",
    [b"", b"{", b"\xff\xfe", b"[]", b'{"name": "x"}', b'{"name": "x", "joints": [{}]}'],
    ids=["empty", "truncated", "not-utf8", "list", "no-joints", "bad-joint"],
)
def test_damaged_entries_are_ignored_and_rewritten(cache, damage):
    path = datasets_dir() / "robots" / "ur5.urdf"
    reference = load_robot(path)
    (entry,) = _entries(cache, "urdf")
    entry.write_bytes(damage)
    _same_robot(load_robot(path), reference)
    assert json.loads(entry.read_bytes())["name"] == reference.name  # parsed again and stored
    robot = load_robot("panda")
    cached_base_parameters(robot, "wrench", known={})
    (bp_entry,) = _entries(cache, "baseparams")
    bp_entry.write_bytes(damage)
    fresh = load_robot("panda")  # a new robot object: nothing in process memory
    again = cached_base_parameters(fresh, "wrench", known={})
    np.testing.assert_array_equal(again.matrix, base_parameters(robot).matrix)


def test_concurrent_writers_never_show_half_an_entry(cache):
    value = {"numbers": list(np.random.default_rng(0).normal(size=20_000))}
    diskcache.store("race", "k", value)
    seen = []
    done = threading.Event()

    def writer():
        for _ in range(20):
            diskcache.store("race", "k", value)

    def reader():
        while not done.is_set() or len(seen) < 10:
            seen.append(diskcache.load("race", "k") == value)  # None (half an entry) fails

    writers = [threading.Thread(target=writer) for _ in range(2)]
    readers = [threading.Thread(target=reader) for _ in range(2)]
    for t in writers + readers:
        t.start()
    for t in writers:
        t.join()
    done.set()
    for t in readers:
        t.join()
    assert len(seen) >= 10 and all(seen)
    assert [p.name for p in (cache / "race").iterdir()] == ["k.json"]  # no temporary left


def test_cached_base_parameters_equal_the_computed_ones(cache):
    for stem in ("panda", "rpr"):
        robot = load_robot(stem)
        for model, known in (("wrench", {}), ("torque", {"my1": 0.0}), ("combined", {})):
            stored = cached_base_parameters(robot, model, known=known)  # computed, stored
            again = cached_base_parameters(load_robot(stem), model, known=known)  # read back
            expected = base_parameters(robot, model, known=known)
            assert stored is expected  # the computation is base_parameters itself
            for got in (stored, again):
                np.testing.assert_array_equal(got.matrix, expected.matrix)
                np.testing.assert_array_equal(got.columns, expected.columns)
                assert got.names == expected.names and got.axes == expected.axes
                assert dict(got.known) == dict(expected.known)
                assert got.unidentifiable == expected.unidentifiable
                assert got.robot_name == robot.name and not got.matrix.flags.writeable
    assert len(_entries(cache, "baseparams")) == 6
