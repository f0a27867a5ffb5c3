"""``ident examples DIR``, ``ident --version`` and ``python -m ident``."""

from __future__ import annotations

import subprocess
import sys

from typer.testing import CliRunner

import ident
from ident.cli import app
from ident.robot import datasets_dir


def test_examples_writes_the_bundled_logs_and_their_readme(tmp_path):
    result = CliRunner().invoke(app, ["examples", str(tmp_path / "ex")])
    assert result.exit_code == 0, result.output
    bundled = sorted(p.name for p in (datasets_dir() / "logs").iterdir() if p.is_file())
    written = sorted(p.name for p in (tmp_path / "ex").iterdir())
    assert written == bundled and "README.md" in written and "planar3_excitation.mcap" in written
    for name in written:
        source = (datasets_dir() / "logs" / name).read_bytes()
        assert (tmp_path / "ex" / name).read_bytes() == source
    assert result.output.count("wrote ") == len(written)


def test_examples_refuses_to_overwrite_other_content_unless_forced(tmp_path):
    (tmp_path / "README.md").write_text("mine")
    result = CliRunner().invoke(app, ["examples", str(tmp_path), "--quiet"])
    assert result.exit_code == 1
    assert result.output.startswith("error: ") and "--force" in result.output
    assert (tmp_path / "README.md").read_text() == "mine"  # nothing lost
    again = CliRunner().invoke(app, ["examples", str(tmp_path), "--quiet", "--force"])
    assert again.exit_code == 0 and again.output == ""
    assert (tmp_path / "README.md").read_bytes() == (
        datasets_dir() / "logs" / "README.md"
    ).read_bytes()


def test_examples_into_a_file_is_one_error_line(tmp_path):
    (tmp_path / "f").write_text("x")
    result = CliRunner().invoke(app, ["examples", str(tmp_path / "f")])
    assert result.exit_code == 1 and result.output.strip().count("\n") == 0
    assert "is not a folder" in result.output


def test_the_examples_readme_commands_name_files_that_exist():
    text = (datasets_dir() / "logs" / "README.md").read_text()
    for name in ("planar3_excitation.mcap", "planar3_excitation.csv", "panda_excitation.mcap"):
        assert name in text and (datasets_dir() / "logs" / name).is_file()


def test_version_option_and_module_entry_point():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output == f"ident {ident.__version__}\n"
    proc = subprocess.run([sys.executable, "-m", "ident", "--version"], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0 and proc.stdout == f"ident {ident.__version__}\n", proc.stderr


def test_the_bundled_data_is_found_as_a_package_resource():
    from importlib.resources import files

    assert datasets_dir() == __import__("pathlib").Path(str(files("ident.datasets")))
    assert {p.stem for p in (datasets_dir() / "robots").glob("*.urdf")} >= {"panda", "planar3"}
