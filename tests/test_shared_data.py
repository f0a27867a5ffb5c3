"""Tests that need the team's ``shared/`` folder skip without it, or fail when it is required."""

from __future__ import annotations

import pytest

from tests.conftest import DATA, shared_dir


def test_a_missing_shared_folder_skips_with_its_reason(monkeypatch, tmp_path):
    monkeypatch.setenv("IDENT_SHARED", str(tmp_path / "absent"))
    monkeypatch.delenv("IDENT_REQUIRE_SHARED", raising=False)
    with pytest.raises(pytest.skip.Exception, match=r"needs the team's shared/realdata/x"):
        shared_dir("realdata", "x")


@pytest.mark.parametrize("value", ["1", "yes"])
def test_a_required_shared_folder_fails_when_missing(monkeypatch, tmp_path, value):
    monkeypatch.setenv("IDENT_SHARED", str(tmp_path / "absent"))
    monkeypatch.setenv("IDENT_REQUIRE_SHARED", value)
    with pytest.raises(pytest.fail.Exception, match="IDENT_REQUIRE_SHARED=1"):
        shared_dir("realdata", "x")


def test_a_present_shared_path_is_returned(monkeypatch, tmp_path):
    (tmp_path / "realdata" / "x").mkdir(parents=True)
    monkeypatch.setenv("IDENT_SHARED", str(tmp_path))
    monkeypatch.setenv("IDENT_REQUIRE_SHARED", "1")
    assert shared_dir("realdata", "x") == tmp_path / "realdata" / "x"


def test_the_shipped_test_data_has_its_source_notes():
    folders = sorted(p for p in DATA.iterdir() if p.is_dir())
    assert [p.name for p in folders] == ["estimates", "reference", "rosbag2-mcap"]
    for folder in folders:
        assert (folder / "SOURCE.md").is_file(), folder
        assert (
            "License" in (folder / "SOURCE.md").read_text()
            or "license" in (folder / "SOURCE.md").read_text()
        )
