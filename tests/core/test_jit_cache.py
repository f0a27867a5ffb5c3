"""numba's cache of the kernels (:mod:`ident._kernels.jit`) and the first-compile notice.

- numba's cache is in ident's cache folder, named by the environment key and the digest of
  :data:`~ident._kernels.jit.SOURCES`, which lists every module numba compiles from (checked
  on the sources: the kernel modules, and those whose names the kernels use);
- a process that has to compile prints ``compiling kernels for first use (about N s); ident
  compile does this once`` on stderr exactly once, and nothing when the kernels are ready;
- the kernels of the ahead-of-time table reach numba in the one signature ``ident compile``
  prepares, whatever the flags of the caller's arrays.

The compiling processes run small kernels (the filters: a few seconds) with ``IDENT_NO_AOT=1``
and an empty ``NUMBA_CACHE_DIR``.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np

from ident._kernels import aot, jit
from ident._kernels.exports import BY_NAME
from ident._kernels.tree import pack_tree
from ident.cli import compile as compile_cli
from ident.robot import load_robot
from tests.conftest import REPO, random_states

PACKAGE = REPO / "ident"
NOTICE = "compiling kernels for first use (about "
DECORATORS = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "stencil"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _compiled_functions(tree: ast.Module) -> list[ast.FunctionDef]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for decorator in node.decorator_list:
                expr = decorator.func if isinstance(decorator, ast.Call) else decorator
                name = expr.attr if isinstance(expr, ast.Attribute) else getattr(expr, "id", "")
                if name in DECORATORS:
                    found.append(node)
    return found


def test_sources_are_every_module_numba_compiles_from():
    """Each module with numba kernels is in SOURCES and imports ident._kernels.flags (which
    points numba at ident's folder) at its top; each ident module whose names a kernel uses
    (kernels, constants, named tuples) is in SOURCES too."""
    listed = set(jit.SOURCES)
    missing, unflagged = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        kernels = _compiled_functions(tree)
        if not kernels:
            continue
        name = path.relative_to(PACKAGE).as_posix()
        if name not in listed:
            missing.append(name)
        top = [n for n in tree.body if isinstance(n, ast.ImportFrom)]
        if not any(
            (n.module == "ident._kernels" and any(a.name == "flags" for a in n.names))
            or n.module == "ident._kernels.flags"
            for n in top
        ):
            unflagged.append(name)
        used = {n.id for k in kernels for n in ast.walk(k) if isinstance(n, ast.Name)}
        for node in top:
            if not (node.module or "").startswith("ident"):
                continue
            if any((a.asname or a.name) in used for a in node.names):
                target = PACKAGE.parent / Path(*node.module.split("."))
                file = target.with_suffix(".py") if target.with_suffix(".py").is_file() else None
                if file is not None and file.relative_to(PACKAGE).as_posix() not in listed:
                    missing.append(f"{file.relative_to(PACKAGE).as_posix()} (used by {name})")
    assert not missing, f"add to ident._kernels.jit.SOURCES: {missing}"
    assert not unflagged, f"import ident._kernels.flags before the decorators: {unflagged}"
    assert all((PACKAGE / name).is_file() for name in jit.SOURCES)


def _python(code: str, env: dict[str, str], timeout: float = 600) -> subprocess.CompletedProcess:
    full = {**os.environ, "PYTHONPATH": str(REPO), **env}
    for name, value in env.items():
        if value is None:
            full.pop(name, None)
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={k: v for k, v in full.items() if v is not None},
        timeout=timeout,
    )


def test_numbas_cache_is_in_idents_cache_unless_told_otherwise(tmp_path):
    code = (
        "import numba, ident.filtering._sos\nfrom ident._kernels import jit\n"
        "print(numba.config.CACHE_DIR)\nprint(jit.folder())\n"
    )
    ours = _python(code, {"IDENT_CACHE_DIR": str(tmp_path), "NUMBA_CACHE_DIR": None})
    assert ours.returncode == 0, ours.stderr
    cache_dir, folder = ours.stdout.split()
    assert cache_dir == folder
    assert Path(folder).parent == tmp_path / "kernels" / aot.key()[:24]
    assert Path(folder).name == f"numba-{jit.sources_digest()[:16]}"
    given = _python(code, {"IDENT_CACHE_DIR": str(tmp_path), "NUMBA_CACHE_DIR": "/x/numba"})
    assert given.stdout.split()[0] == "/x/numba"
    off = _python(code, {"IDENT_NO_CACHE": "1", "NUMBA_CACHE_DIR": None})
    assert off.stdout.splitlines() == ["", "None"]  # numba's default: beside the sources


_FILTERS = """
import sys
import numpy as np
from ident.cli.compile import first_compile_notice
first_compile_notice(sys.argv[1:])
from ident._kernels.aot import kernel
rng = np.random.default_rng(0)
sos = np.array([[0.02, 0.04, 0.02, 1.0, -1.56, 0.64]])
x = rng.normal(size=(50, 3))
kernel("sosfilt_kernel")(sos, x, np.zeros((1, 2, 3)), np.empty_like(x))
hist, chunk = rng.normal(size=(4, 3)), rng.normal(size=(20, 3))
kernel("delayed_minus_derivative")(hist, chunk, hist, chunk, 1e-3, np.empty_like(chunk))
kernel("sosfilt_kernel")(sos, x[:, :2].copy(), np.zeros((1, 2, 2)), np.empty((50, 2)))
print("ran")
"""


def test_the_notice_is_printed_once_by_a_process_that_compiles_and_never_when_ready(tmp_path):
    """Two kernels compiled (plus a second call): one line, before the compiling; the same
    process again with numba's cache filled: nothing."""
    env = {"IDENT_NO_AOT": "1", "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    cold = _python(_FILTERS, env)
    assert cold.returncode == 0, cold.stderr[-3000:]
    notices = [line for line in cold.stderr.splitlines() if line.startswith(NOTICE)]
    assert len(notices) == 1, cold.stderr
    assert notices[0].endswith(" s); ident compile does this once")
    seconds = int(notices[0][len(NOTICE) :].split()[0])
    # the default group, identify, that ident compile has not compiled into this cache
    assert seconds == compile_cli._rounded(jit.GROUPS["identify"].seconds)
    assert cold.stdout.strip() == "ran"
    warm = _python(_FILTERS, env)
    assert warm.returncode == 0, warm.stderr[-3000:]
    assert NOTICE not in warm.stderr, warm.stderr
    assert warm.stdout.strip() == "ran"


def test_ident_compile_prints_progress_not_the_notice(tmp_path):
    """``first_compile_notice`` subscribes nothing for ``ident compile`` itself."""
    code = (
        "from ident.cli.compile import first_compile_notice\nfrom ident._kernels import jit\n"
        "first_compile_notice(['compile', '--only', 'identify'])\nprint(len(jit._SUBSCRIBERS))\n"
        "first_compile_notice(['--quiet', 'simulate', '--robot', 'panda'])\n"
        "print(len(jit._SUBSCRIBERS), *jit._STATE['groups'])\n"
    )
    proc = _python(code, {})
    assert proc.stdout.splitlines() == ["0", "1 simulate identify"], proc.stderr


def test_the_estimate_counts_what_ident_compile_has_not_compiled(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    simulate, identify = jit.GROUPS["simulate"].seconds, jit.GROUPS["identify"].seconds
    assert jit.warmed() == set()
    assert jit.estimate("ident.simulate._loop", ["simulate"]) == simulate
    assert jit.estimate("ident.filtering._sos", ["simulate"]) == simulate + identify
    assert jit.estimate("ident.filtering._sos", []) == identify
    jit.mark_warmed(["simulate"])
    assert jit.warmed() == {"simulate"}
    assert jit.estimate("ident.filtering._sos", ["simulate", "identify"]) == identify
    # compiling anyway in a prepared group (another signature): that group's time
    assert jit.estimate("ident.simulate._loop", ["simulate"]) == simulate
    record = json.loads((tmp_path / jit.WARM).read_text())
    record["stamp"] = "another environment"
    (tmp_path / jit.WARM).write_text(json.dumps(record))
    assert jit.warmed() == set()


def test_table_kernels_reach_numba_in_one_signature():
    """Writeable or read-only inputs, numpy or Python scalars: the JIT is called with
    :func:`~ident._kernels.aot.jit_signature`, the types ``ident compile`` compiles."""
    robot = load_robot("panda")
    q, dq, ddq = random_states(robot, 10, seed=0)
    frozen = q.copy()
    frozen.setflags(write=False)
    out = np.empty((10, 6, robot.n_params))
    kernel = aot.Kernel(BY_NAME["wrench_regressor"])
    seen = set()
    for args in [(pack_tree(robot), q, dq, ddq, out), (pack_tree(robot), frozen, dq, ddq, out)]:
        converted = tuple(c(v) for c, v in zip(kernel._converts, args, strict=True))
        seen.add(tuple(numba.typeof(v) for v in converted))
    assert seen == {aot.jit_signature(BY_NAME["wrench_regressor"])}
    assert q.flags.writeable and out.flags.writeable  # the caller's arrays are left alone
    central = aot.Kernel(BY_NAME["delayed_minus_derivative"])
    for dt in (1e-3, np.float64(1e-3), np.float32(0.5), 1):
        assert numba.typeof(central._converts[4](dt)) == numba.float64


def test_canonical_gives_one_type_and_copies_only_what_is_not_contiguous():
    a = np.arange(6.0).reshape(2, 3)
    frozen = a.copy()
    frozen.setflags(write=False)
    strided = np.arange(12.0).reshape(2, 6)[:, ::2]
    types = {numba.typeof(jit.canonical(x)) for x in (a, frozen, strided, a.T.copy().T)}
    assert len(types) == 1 and not next(iter(types)).mutable
    view = jit.canonical(a)
    assert np.shares_memory(view, a) and a.flags.writeable
    assert np.array_equal(jit.canonical(strided), strided)
    tree = pack_tree(load_robot("rpr"))
    assert type(jit.canonical(tree)) is type(tree)
    assert all(not f.flags.writeable for f in jit.canonical(tree))


def test_the_command_table_names_commands_and_groups():
    import typer

    from ident.cli.app import app

    commands = set(typer.main.get_command(app).commands)
    assert set(compile_cli.COMMAND_GROUPS) <= commands
    for groups in [*compile_cli.COMMAND_GROUPS.values(), compile_cli.DEFAULT_GROUPS]:
        assert set(groups) <= set(jit.GROUPS)
