"""Every way the CLI can fail on bad input ends in exactly one ``error:`` line on stderr and
exit code 1: no traceback, no usage box (exit 2 is kept for usage errors only).

Each case is its own process running the CLI (forked from one interpreter that imported it,
see tests/cli_runs.py; two cases also in a fresh ``python -m ident.cli``). Before:
``--filter butter:300:5`` printed a 60-line traceback (OverflowError), ``first:1e-320`` and
``butter:4:1e-300`` too, ``butter:4:1e-5`` was killed for memory (it asked for 55 GiB), an
unreadable file or a directory given as the estimate exited 2 with a usage box, and
``--out DIR``, ``--report FILE``, a one-sample log, a non-UTF-8 ``--known`` file and
``serve --data-dir FILE`` ended in tracebacks.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ident.robot import datasets_dir
from tests.cli_runs import error_lines, one_error_line, run_cli, run_cli_many

MCAP = datasets_dir() / "logs" / "planar3_excitation.mcap"
H = "t,q1,q2,q3,dq1,dq2,dq3,fx,fy,tz"


def unreadable(folder: Path, name: str) -> Path:
    """A path that exists and cannot be read, for root too (a write-only /proc file)."""
    path = folder / name
    if os.geteuid() == 0:
        path.symlink_to("/proc/sys/vm/drop_caches")  # mode 0200: EACCES on open for reading
    else:
        path.write_bytes(MCAP.read_bytes())
        path.chmod(0)
    return path


def identify(log, out, *more: str) -> list[str]:
    return ["identify", str(log), "--robot", "planar3", "--out", str(out), "--quiet", *more]


def feedforward(estimate, out) -> list[str]:
    return ["feedforward", str(estimate), "--robot", "planar3", "--out", str(out)]


def build_cases(d: Path) -> dict[str, tuple[list[str], str]]:
    """name -> (arguments, text the error line must hold)."""
    e = d / "estimate.json"
    folder = d / "folder.csv"
    folder.mkdir()
    (d / "estimate-dir.json").mkdir()
    (d / "afile").write_text("x")
    (d / "known.txt").write_bytes(b"\xff\xfe\x00")
    (d / "empty-estimate.json").write_text("")
    logs = {
        "empty.csv": b"",
        "empty.mcap": b"",
        "header.csv": (H + "\n").encode(),
        "nan.csv": (H + "\n" + "\n".join([",".join(["nan"] * 10)] * 50)).encode(),
        "one.csv": (H + "\n0," + ",".join(["0.1"] * 9) + "\n").encode(),
        "text.csv": (H + "\n" + ",".join("abcdefghij") + "\n").encode(),
    }
    for name, content in logs.items():
        (d / name).write_bytes(content)
    nyquist = "cutoff 600 Hz must be below the Nyquist frequency 500 Hz of the log (dt=1 ms)"
    return {
        # filters invalid for the log's rate, degenerate filter parameters
        "butter:4:600": (identify(MCAP, e, "--filter", "butter:4:600"), nyquist),
        "butter:4:400": (
            identify(MCAP, e, "--filter", "butter:4:400"),
            "too close to the Nyquist frequency 500 Hz of the log (dt=1 ms)",
        ),
        "butter:300:5": (
            identify(MCAP, e, "--filter", "butter:300:5"),
            "Butterworth order must be between 1 and 12, got 300",
        ),
        "first:1e-320": (
            identify(MCAP, e, "--filter", "first:1e-320"),
            "filter bandwidth must be a positive finite number of rad/s, got 1e-320",
        ),
        "first:nan": (identify(MCAP, e, "--filter", "first:nan"), "positive finite number"),
        "butter:4:1e-300": (
            identify(MCAP, e, "--filter", "butter:4:1e-300"),
            "is too slow for the log (dt=1 ms)",
        ),
        "butter:4:1e-5": (
            identify(MCAP, e, "--filter", "butter:4:1e-5"),
            "is too slow for the log (dt=1 ms)",
        ),
        # unreadable files
        "unreadable.csv": (["inspect", str(unreadable(d, "u.csv"))], "Permission denied"),
        "unreadable.mcap": (["inspect", str(unreadable(d, "u.mcap"))], "Permission denied"),
        "unreadable-log": (identify(unreadable(d, "v.mcap"), e), "Permission denied"),
        "unreadable-estimate": (
            feedforward(unreadable(d, "u.json"), d / "t.csv"),
            "Permission denied",
        ),
        # directories where files are expected, files where directories are
        "log-is-a-directory": (identify(folder, e), "is a directory"),
        "estimate-is-a-directory": (
            feedforward(d / "estimate-dir.json", d / "t.csv"),
            "is a directory, expected a file",
        ),
        "out-is-a-directory": (identify(MCAP, folder), "Is a directory"),
        "report-is-a-file": (identify(MCAP, e, "--report", str(d / "afile")), "File exists"),
        "data-dir-is-a-file": (["serve", "--data-dir", str(d / "afile")], "not a directory"),
        # empty, zero-length and degenerate logs
        "empty.csv": (identify(d / "empty.csv", e), "empty file or empty header line"),
        "empty.mcap": (identify(d / "empty.mcap", e), "expected the MCAP magic"),
        "header.csv": (identify(d / "header.csv", e), "no data rows below the header"),
        "nan.csv": (identify(d / "nan.csv", e), "expected finite numbers"),
        "one.csv": (identify(d / "one.csv", e), "at least two are needed"),
        "text.csv": (identify(d / "text.csv", e), "expected a number"),
        "inspect-empty.mcap": (["inspect", str(d / "empty.mcap")], "expected the MCAP magic"),
        # option files that are not what they should be
        "known-not-text": (
            identify(MCAP, e, "--known", str(d / "known.txt")),
            "--known file",
        ),
        "empty-estimate": (
            feedforward(d / "empty-estimate.json", d / "t.csv"),
            "empty; expected the JSON of ident identify",
        ),
    }


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli-errors")
    cases = build_cases(folder)
    control = folder / "control.json"
    extra = [
        identify(MCAP, control, "--filter", "butter:4:300"),  # positive control
        ["identify", str(MCAP), "--no-such-option"],  # a usage error
    ]
    *results, positive, usage = run_cli_many([*(args for args, _ in cases.values()), *extra])
    return {
        "cases": dict(zip(cases, results, strict=True)),
        "expected": {k: v[1] for k, v in cases.items()},
        "control": (positive, control),
        "usage": usage,
    }


def _names() -> list[str]:
    """The case names (at collection time, from cases built in a scratch folder)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return list(build_cases(Path(d)))


@pytest.mark.parametrize("name", _names())
def test_one_error_line_and_exit_1(runs, name):
    line = one_error_line(runs["cases"][name])
    assert runs["expected"][name] in line, line


def test_the_bundled_log_with_a_filter_just_inside_the_limits_is_the_positive_control(runs):
    run, out = runs["control"]
    assert run.returncode == 0, run.stderr
    assert not error_lines(run.stderr)
    assert out.stat().st_size > 100


@pytest.mark.slow
def test_in_a_fresh_interpreter_too(tmp_path):
    """Two cases through ``python -m ident.cli`` itself (no fork)."""
    run = run_cli(*identify(MCAP, tmp_path / "e.json", "--filter", "butter:4:600"))
    assert "must be below the Nyquist frequency 500 Hz" in one_error_line(run)
    run = run_cli("inspect", str(unreadable(tmp_path, "x.csv")))
    assert "cannot read (Permission denied)" in one_error_line(run)


def test_usage_errors_keep_exit_code_2(runs):
    assert runs["usage"].returncode == 2 and "No such option" in runs["usage"].stderr
