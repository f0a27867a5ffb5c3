"""Start-up budget: what a fresh process imports for ``import ident``, ``ident --help`` and a
real ``ident identify`` run.

Each case runs in its own interpreter (a test process has imported everything already) and
reports ``sys.modules`` at its end. cvxpy (with scipy.stats) costs about 1 s of CPU to import,
scipy.signal 0.9 s, matplotlib 0.5 s: they belong to the commands that use them
(``--physical``/``--method constrained``, ``--report``), not to start-up or to a plain fit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from ident._kernels import aot
from tests.conftest import REPO

HEAVY = ("cvxpy", "matplotlib", "scipy.stats", "scipy.signal", "pandas")
#: not imported by --help either: they cost 0.2-0.6 s before typer has printed anything
NUMERIC = ("numpy", "numba", "scipy", "pinocchio")

_PROBE = (
    "import atexit, json, sys\natexit.register(lambda: print(json.dumps(sorted(sys.modules))))\n"
)


def _modules(code: str, tmp_path, env: dict[str, str] | None = None) -> set[str]:
    """The modules a fresh interpreter holds after running ``code`` (which may exit 0)."""
    script = tmp_path / "probe.py"
    script.write_text(_PROBE + code)
    proc = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
        env={**os.environ, **(env or {})},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return set(json.loads(proc.stdout.strip().splitlines()[-1]))


def _run_cli(args: list[str]) -> str:
    """A script that runs ``ident ARGS`` in its own process and fails on a non-zero exit."""
    return (
        "import sys\nfrom ident.cli import main\n"
        f"sys.argv = ['ident', *{args!r}]\n"
        "try:\n    main()\nexcept SystemExit as exc:\n    assert not exc.code, exc.code\n"
    )


def _loaded(modules: set[str], names) -> list[str]:
    return [name for name in names if name in modules]


def test_import_ident_is_free(tmp_path):
    modules = _modules("import ident\n", tmp_path)
    assert _loaded(modules, HEAVY + NUMERIC) == []


def test_help_imports_no_numerics(tmp_path):
    modules = _modules(_run_cli(["--help"]), tmp_path)
    assert "typer" in modules  # the probe ran the CLI
    assert _loaded(modules, HEAVY + NUMERIC) == []


@pytest.mark.parametrize("kernels", ["compiled", "jit"])
@pytest.mark.parametrize("log", ["planar3_excitation.mcap", "planar3_excitation.csv"])
def test_identify_of_a_filtered_wrench_log_imports_only_what_it_uses(tmp_path, log, kernels):
    """The default row form (Butterworth-filtered wrench, no accelerations), method wls; with
    the kernels compiled ahead of time (the run's ``ident compile``) numba is not imported."""
    if kernels == "compiled" and aot.extension() is None:
        pytest.skip("no kernels compiled ahead of time for this run: numba's JIT")
    out = tmp_path / "est.json"
    args = ["identify", str(REPO / "datasets" / "logs" / log), "--robot", "planar3"]
    env = {"IDENT_NO_AOT": "1"} if kernels == "jit" else {}
    code = _run_cli([*args, "--out", str(out), "--quiet"])
    _modules(code, tmp_path, env)  # a first run fills the cache of the robot's base parameters
    modules = _modules(code, tmp_path, env)
    assert json.loads(out.read_text())["method"] == "wls"  # the probe really identified
    assert "ident.identification.batch" in modules
    assert ("numba" in modules) == (kernels == "jit")
    # the budget of the identify path: numpy and what the log needs (numpy's LAPACK, numpy's
    # CSV parser in the common case); not scipy (0.2-0.3 s), pandas (0.3 s) or the heavy ones.
    # numba itself imports scipy (its dependency check), so the JIT's run holds it.
    outside = ("pandas", *HEAVY) if kernels == "jit" else ("scipy", "pandas", *HEAVY)
    assert _loaded(modules, outside) == []


def test_constrained_and_report_still_import_what_they_need(tmp_path):
    """The other side of the budget: --physical loads cvxpy, --report loads matplotlib."""
    out, report = tmp_path / "est.json", tmp_path / "report"
    log = str(REPO / "datasets" / "logs" / "planar3_excitation.mcap")
    args = ["identify", log, "--robot", "planar3", "--physical", "--out", str(out)]
    modules = _modules(_run_cli([*args, "--report", str(report), "--quiet"]), tmp_path)
    assert (report / "estimates.png").is_file()
    assert _loaded(modules, ("cvxpy", "matplotlib")) == ["cvxpy", "matplotlib"]


def test_a_process_with_the_kernels_ready_prints_no_compile_notice(tmp_path):
    """After ``ident compile`` (the run's, into its cache) an ``ident identify`` that runs the
    numba kernels (``IDENT_NO_AOT=1``) loads them from numba's cache: the CLI's first-compile
    notice (installed before every command) stays silent, and numba is what ran."""
    from ident._kernels import jit

    if "identify" not in jit.warmed():
        pytest.skip("ident compile has not filled numba's cache for this run")
    out = tmp_path / "est.json"
    log = str(REPO / "datasets" / "logs" / "planar3_excitation.mcap")
    script = tmp_path / "probe.py"
    script.write_text(_PROBE + _run_cli(["identify", log, "--robot", "planar3", "--out", str(out)]))
    proc = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
        env={**os.environ, "IDENT_NO_AOT": "1"},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "numba" in json.loads(proc.stdout.strip().splitlines()[-1])
    assert "compiling kernels for first use" not in proc.stderr, proc.stderr
