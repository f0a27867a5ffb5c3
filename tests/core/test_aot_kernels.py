"""The kernels compiled ahead of time (``ident compile``) against the numba kernels they come from.

The extension of the run (``ident compile`` in a child process, into the run's own cache folder,
which the processes the tests start also use); every exported kernel is then called
through it and through numba on the same inputs, and the outputs must be equal bit for bit (the
same functions, compiled with the same flags for the same CPU). A fresh ``ident identify``
process with the extension must not import numba and must write the JIT's estimate exactly.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ident._kernels import aot
from ident._kernels.exports import BY_NAME, EXPORTS, TREE
from ident._kernels.tree import pack_tree
from ident.ingest.mcap.cdr import (
    MALFORMED,
    NOT_CDR_LE,
    OK,
    OTHER_LAYOUT,
    OTHER_NAMES,
    RECORD_TRUNCATED,
    encode_joint_states,
    encode_wrench_stamped,
    joint_names_le,
)
from ident.robot import load_robot
from tests.conftest import AOT_CACHE, REPO, random_states

HAS_CC = any(shutil.which(cc) for cc in ("cc", "gcc", "clang"))
pytestmark = pytest.mark.skipif(not HAS_CC, reason="no C compiler: the kernels stay JIT")


def _cli(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ident.cli", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), **env},
        timeout=900,
    )


@pytest.fixture(scope="session")
def aot_env() -> dict[str, str]:
    """The environment of processes that find the extension (built once per change, locked:
    in :data:`tests.conftest.AOT_CACHE`, not the user's cache)."""
    root = AOT_CACHE  # shared by the xdist workers and later runs
    env = {"IDENT_CACHE_DIR": str(root)}
    proc = _cli(["compile", "--only", "identify"], env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    compiled = f"  identify: {len(EXPORTS)} kernels ahead of time in "
    assert proc.stdout.startswith("up to date: ") or compiled in proc.stdout, proc.stdout
    return env


@pytest.fixture(scope="session")
def extension(aot_env):
    saved = os.environ["IDENT_CACHE_DIR"]
    os.environ["IDENT_CACHE_DIR"] = aot_env["IDENT_CACHE_DIR"]
    try:
        return aot.load(aot.folder())
    finally:
        os.environ["IDENT_CACHE_DIR"] = saved


def _both(extension, name: str, make_args):
    """Run kernel ``name`` ahead of time and JIT-compiled, each on fresh ``make_args()``."""
    kernel = aot.Kernel(BY_NAME[name], extension)
    assert kernel.ahead_of_time
    args_aot, args_jit = make_args(), make_args()
    assert kernel.fits(args_aot), f"{name}: the test's arguments must have the compiled types"
    out_aot = kernel(*args_aot)
    out_jit = kernel.jit()(*args_jit)
    return (args_aot, out_aot), (args_jit, out_jit)


def _assert_same(first, second) -> None:
    for a, b in zip(first, second, strict=True):
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and a.shape == b.shape
            assert np.array_equal(a, b), "ahead-of-time and JIT results differ"
        else:
            assert a == b


@pytest.mark.parametrize("robot_name", ["panda", "rpr"])
@pytest.mark.parametrize(
    "name",
    [e.name for e in EXPORTS if e.module == "ident._kernels.regressors"],
)
def test_regressor_kernels_equal_the_jit_bit_for_bit(extension, name, robot_name):
    """Every batched regressor, a 7-DOF arm and a prismatic joint, 3 chunks of samples."""
    robot = load_robot(robot_name)
    tree = pack_tree(robot)
    n, p = robot.n_joints, robot.n_params
    q, dq, ddq = random_states(robot, 1100, seed=3)
    rows = 6 if "torque" not in name else n
    cols = np.arange(0, p, 3, dtype=np.int64)
    known = np.array([1, p - 1], dtype=np.int64)
    values = np.array([0.25, -1.5])
    width = cols.size + 1 if name == "gravity_momentum_columns" else p

    def out():
        return np.full((q.shape[0], rows, width), np.nan)

    make = {
        "wrench_regressor": lambda: (tree, q, dq, ddq, out()),
        "momentum_regressor": lambda: (tree, q, dq, out()),
        "gravity_regressor": lambda: (tree, q, out()),
        "gravity_momentum_regressor": lambda: (tree, q, dq, out(), out()),
        "gravity_momentum_columns": lambda: (tree, q, dq, cols, known, values, out(), out()),
        "torque_regressor": lambda: (tree, q, dq, dq * 0.5, ddq, True, out()),
        "momentum_torque_regressor": lambda: (tree, q, dq, out(), out()),
    }[name]
    (args_aot, _), (args_jit, _) = _both(extension, name, make)
    _assert_same(args_aot, args_jit)
    assert np.isfinite(args_aot[-1]).all()  # every output element written


def test_sosfilt_equals_the_jit_bit_for_bit(extension):
    """Two stable sections (fast-math flags kept), 12 channels, the state carried."""
    rng = np.random.default_rng(5)
    sos = np.array([[0.02, 0.04, 0.02, 1.0, -1.56, 0.64], [1.0, -2.0, 1.0, 1.0, -1.8, 0.81]])
    x = rng.normal(size=(3000, 12))
    zi = rng.normal(size=(2, 2, 12))
    (args_aot, _), (args_jit, _) = _both(
        extension, "sosfilt_kernel", lambda: (sos, x, zi.copy(), np.empty_like(x))
    )
    _assert_same(args_aot, args_jit)


@pytest.mark.parametrize("n", [4096, 3, 1])
def test_central_derivative_rows_equal_numpy_and_the_jit_bit_for_bit(extension, n):
    """``z^-2 G - D4 H`` over the history and a chunk (also shorter than the history): the
    numpy expression it replaces, to the last bit, ahead of time and JIT-compiled."""
    rng = np.random.default_rng(n)
    m, dt = 37, 1e-3
    hist_g, hist_h = rng.normal(size=(4, m)), rng.normal(size=(4, m)) * 50.0
    g, h = rng.normal(size=(n, m)), rng.normal(size=(n, m)) * 50.0
    ext_g, ext_h = np.concatenate([hist_g, g]), np.concatenate([hist_h, h])
    d4 = (ext_h[0:n] - 8.0 * ext_h[1 : n + 1] + 8.0 * ext_h[3 : n + 3] - ext_h[4 : n + 4]) / (
        12.0 * dt
    )
    expected = ext_g[2 : n + 2] - d4
    (args_aot, _), (args_jit, _) = _both(
        extension,
        "delayed_minus_derivative",
        lambda: (hist_g, g, hist_h, h, dt, np.empty_like(g)),
    )
    _assert_same(args_aot, args_jit)
    assert np.array_equal(args_aot[-1], expected)


def _payloads(rng) -> tuple[list[bytes], list[bytes]]:
    """JointState payloads (the fast path and each reason for the general one), WrenchStamped."""
    m, names = 40, ("j1", "j2", "j3")
    stamps = np.arange(m, dtype=np.int64) * 1_000_000 + 1_700_000_000_000_000_000
    q, dq, tau = (rng.normal(size=(m, 3)) for _ in range(3))
    joints = encode_joint_states(stamps, names, q, dq, tau, frame_id="base")
    joints += encode_joint_states(stamps[:3], names, q[:3], None, None)  # no dq, tau
    joints += encode_joint_states(stamps[:2], ("a", "b", "c"), q[:2], dq[:2], tau[:2])
    joints += encode_joint_states(stamps[:2], names[:2], q[:2, :2], dq[:2, :2], None)
    joints += [joints[0][:30], b"\x00\x00" + joints[0][2:], b"\x00"]  # cut, big-endian, tiny
    raw = joint_names_le(joints[0])[1]
    at = joints[0].index(raw) + len(raw)
    at += -(at - 4) % 4  # the position count, after the names
    joints.append(joints[0][:at] + struct.pack("<I", 2) + joints[0][at + 4 :])  # 2 of 3
    wrenches = encode_wrench_stamped(stamps, rng.normal(size=(m, 6)), frame_id="ft")
    wrenches += [wrenches[0][:40], b"\x00\x00" + wrenches[0][2:]]
    return joints, wrenches


def _chunk(payloads: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    buf = b"".join(payloads)
    lengths = np.array([len(p) for p in payloads], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return np.frombuffer(buf, dtype=np.uint8), starts, lengths


def test_cdr_decoders_equal_the_jit_bit_for_bit(extension):
    """Both decoders on payloads that take every status code."""
    joints, wrenches = _payloads(np.random.default_rng(7))
    buf, starts, lengths = _chunk(joints)
    ref = np.frombuffer(joint_names_le(joints[0])[1], dtype=np.uint8)
    m = starts.size

    def joint_args():
        outs = (np.zeros(m, np.int64), *(np.zeros((m, 3)) for _ in range(3)))
        return (
            buf,
            starts,
            lengths,
            ref,
            3,
            *outs,
            np.zeros(m, np.int8),
            np.zeros((m, 2), np.int32),
        )

    (args_aot, _), (args_jit, _) = _both(extension, "decode_joint_states", joint_args)
    _assert_same(args_aot, args_jit)
    assert {OK, OTHER_NAMES, OTHER_LAYOUT, MALFORMED, NOT_CDR_LE} <= set(args_aot[9].tolist())

    buf, starts, lengths = _chunk(wrenches)
    m = starts.size

    def wrench_args():
        return (buf, starts, lengths, np.zeros(m, np.int64), np.zeros((m, 6)), np.zeros(m, np.int8))

    (args_aot, _), (args_jit, _) = _both(extension, "decode_wrench_stamped", wrench_args)
    _assert_same(args_aot, args_jit)
    assert {OK, MALFORMED, NOT_CDR_LE} <= set(args_aot[5].tolist())


def _records(payloads: list[bytes]) -> bytes:
    """MCAP message records (opcode 5: channel, sequence, log and publish time, payload)."""
    out = b""
    for i, payload in enumerate(payloads):
        body = struct.pack("<HIQQ", 3, i, 1000 + i, 2000 + i) + payload
        out += struct.pack("<BQ", 5, len(body)) + body
    return out + struct.pack("<BQ", 0x0C, 4) + b"meta"


@pytest.mark.parametrize("cut", [0, 7])
def test_index_records_equals_the_jit(extension, cut):
    """The record index (a tuple of new arrays and two integers), whole and truncated."""
    joints, _ = _payloads(np.random.default_rng(8))
    data = _records(joints)
    buf = np.frombuffer(data[: len(data) - cut], dtype=np.uint8)
    (_, out_aot), (_, out_jit) = _both(extension, "index_records", lambda: (buf,))
    _assert_same(out_aot, out_jit)
    assert (out_aot[5] == RECORD_TRUNCATED) == (cut > 0)
    assert out_aot[0].size == len(joints) + (cut == 0)


def test_other_argument_types_run_the_jit(extension):
    """A strided, float32, wrongly shaped or read-only output argument never reaches the
    compiled code (it does not check types itself): the numba kernel runs, same results."""
    robot = load_robot("panda")
    tree = pack_tree(robot)
    q, dq, ddq = random_states(robot, 600, seed=1)
    kernel = aot.Kernel(BY_NAME["wrench_regressor"], extension)
    out = np.empty((600, 6, robot.n_params))
    assert kernel.fits((tree, q, dq, ddq, out))
    wide = np.zeros((600, 14))
    wide[:, ::2] = q
    readonly = out.copy()
    readonly.setflags(write=False)
    for args in [
        (tree, wide[:, ::2], dq, ddq, out),
        (tree, q.astype(np.float32), dq, ddq, out),
        (tree, q[:, :, None], dq, ddq, out),
        (tree, q, dq, ddq, readonly),
        (tree._replace(parents=tree.parents.astype(np.int32)), q, dq, ddq, out),
        (tuple(tree), q, dq, ddq, out),
        (tree, q, dq, ddq),
    ]:
        assert not kernel.fits(args)
    strided = np.empty_like(out)
    kernel(tree, wide[:, ::2], dq, ddq, strided)
    kernel(tree, q, dq, ddq, out)
    assert np.array_equal(strided, out)


def test_parallel_kernels_switch_to_the_jit_after_the_serial_budget(extension, monkeypatch):
    """Ski rental: once serial calls of prange kernels have taken what numba's threads would
    save, the parallel JIT runs them (same results); never with one CPU."""
    robot = load_robot("panda")
    tree = pack_tree(robot)
    q, _, _ = random_states(robot, 700, seed=2)
    kernel = aot.Kernel(BY_NAME["gravity_regressor"], extension)
    first, later = np.empty((700, 6, 70)), np.empty((700, 6, 70))
    monkeypatch.setattr(aot, "_SERIAL", [0.0])
    kernel(tree, q, first)
    assert kernel._call == kernel._parallel
    monkeypatch.setattr(aot, "_cpus", lambda: 2)
    assert aot.serial_budget() == pytest.approx(2 * aot.STARTUP)
    monkeypatch.setattr(aot, "_SERIAL", [aot.serial_budget()])
    kernel(tree, q, later)
    assert kernel._call is kernel.jit()
    assert np.array_equal(first, later)
    monkeypatch.setattr(aot, "_cpus", lambda: 1)
    assert aot.serial_budget() == float("inf")


def test_the_table_matches_the_kernels():
    """Each export names a numba kernel with as many parameters as specs and the same
    ``parallel`` option, and the tree spec is what :func:`pack_tree` makes, for every robot."""
    import importlib

    for export in EXPORTS:
        dispatcher = getattr(importlib.import_module(export.module), export.name)
        assert dispatcher.py_func.__code__.co_argcount == len(export.args), export.name
        assert bool(dispatcher.targetoptions.get("parallel")) == export.parallel, export.name
    check = aot.Kernel(BY_NAME["gravity_regressor"])._checks[0]
    for name in ("planar3", "ur5", "panda", "puma560", "rpr"):
        tree = pack_tree(load_robot(name))
        assert len(tree) == len(TREE) and check(tree), name


def test_a_changed_source_or_library_is_not_loaded(extension, aot_env, tmp_path):
    """The manifest check: another environment key, a kernel source whose digest differs (an
    edit since the build), or a replaced library mean JIT."""
    built = Path(aot_env["IDENT_CACHE_DIR"]) / "kernels" / aot.key()[:24]
    assert aot.manifest(built)["exports"] == [e.name for e in EXPORTS]
    for tamper in ("key", "source", "library"):
        copy = tmp_path / tamper
        shutil.copytree(built, copy)
        record = json.loads((copy / aot.MANIFEST).read_text())
        library = copy / record["library"]["file"]
        shutil.copystat(built / record["library"]["file"], library)  # same stat as built
        record["library"]["stat"] = [library.stat().st_size, library.stat().st_mtime_ns]
        if tamper == "key":
            record["key"] = "0" * 64
        elif tamper == "source":
            record["sources"]["_kernels/kinematics.py"] = "0" * 64
        (copy / aot.MANIFEST).write_text(json.dumps(record))
        if tamper == "library":
            library.write_bytes(library.read_bytes() + b"\0")
        with pytest.raises(ValueError):
            aot.manifest(copy)
    assert aot.manifest(built)


def test_identify_runs_without_numba_and_writes_the_jit_estimate(aot_env, tmp_path):
    """A fresh ``ident identify`` of the bundled Panda MCAP log: the extension is used (no
    numba in the process), and the estimate equals the JIT's to the last bit."""
    log = REPO / "datasets" / "logs" / "panda_excitation.mcap"
    probe = (
        "import atexit, sys\n"
        "atexit.register(lambda: print('numba' in sys.modules))\n"
        "from ident.cli import main\n"
        f"sys.argv = ['ident', 'identify', {str(log)!r}, '--robot', 'panda', '--quiet', "
        f"'--out', sys.argv[1]]\n"
        "try:\n    main()\nexcept SystemExit as exc:\n    assert not exc.code, exc.code\n"
    )
    script = tmp_path / "probe.py"
    script.write_text(probe)
    results = {}
    for case, extra in (("aot", {}), ("jit", {"IDENT_NO_AOT": "1"})):
        out = tmp_path / f"{case}.json"
        proc = subprocess.run(
            [sys.executable, str(script), str(out)],
            capture_output=True,
            text=True,
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO), **aot_env, **extra},
            timeout=900,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        results[case] = (proc.stdout.strip().splitlines()[-1], json.loads(out.read_text()))
    assert results["aot"][0] == "False" and results["jit"][0] == "True"
    aot_est, jit_est = results["aot"][1], results["jit"][1]
    for field in ("values", "std", "covariance"):
        assert np.array_equal(np.asarray(aot_est[field]), np.asarray(jit_est[field])), field


def _broken_copy(aot_env, tmp_path) -> Path:
    """A cache whose extension does not load (its library not a library, the manifest matching it),
    with the run's numba cache (the kernels ready for the JIT)."""
    built = Path(aot_env["IDENT_CACHE_DIR"]) / "kernels" / aot.key()[:24]
    copy = tmp_path / "cache" / "kernels" / aot.key()[:24]
    shutil.copytree(built, copy, ignore=shutil.ignore_patterns("*.lock"))
    record = json.loads((copy / aot.MANIFEST).read_text())
    library = copy / record["library"]["file"]
    # not an ELF file: dlopen refuses it (a cut ELF whose segments lie past the end of the file
    # would be mapped and crash the process with SIGBUS; the manifest's size catches that one)
    library.write_bytes(b"not a shared library\n" * 512)
    record["library"]["stat"] = [library.stat().st_size, library.stat().st_mtime_ns]
    (copy / aot.MANIFEST).write_text(json.dumps(record))
    aot.manifest(copy)  # current as far as the manifest goes
    with pytest.raises(ImportError):
        aot.load(copy)
    return tmp_path / "cache"


def test_a_library_that_does_not_load_runs_the_jit_with_the_same_estimate(aot_env, tmp_path):
    """The fallback: an extension that fails to import means numba's JIT, from numba's cache
    when ``ident compile`` filled it (no notice), and the estimate of the extension."""
    from ident._kernels import jit

    log = REPO / "datasets" / "logs" / "planar3_excitation.mcap"
    cache = _broken_copy(aot_env, tmp_path)
    ready = "identify" in _warmed(aot_env)
    results = {}
    for case, env in (("aot", aot_env), ("broken", {"IDENT_CACHE_DIR": str(cache)})):
        out = tmp_path / f"{case}.json"
        args = ["identify", str(log), "--robot", "planar3", "--quiet", "--out", str(out)]
        proc = _cli(args, {**env, "NUMBA_CACHE_DIR": ""})
        assert proc.returncode == 0, proc.stderr[-3000:]
        results[case] = json.loads(out.read_text())
        if case == "broken" and ready:
            assert "compiling kernels for first use" not in proc.stderr, proc.stderr
    for field in ("values", "std", "covariance"):
        assert np.array_equal(
            np.asarray(results["aot"][field]), np.asarray(results["broken"][field])
        ), field
    assert jit.GROUPS["identify"].modules  # the group the broken extension falls back to


def _warmed(env: dict[str, str]) -> set[str]:
    proc = subprocess.run(
        [sys.executable, "-c", "from ident._kernels import jit; print(*sorted(jit.warmed()))"],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), "NUMBA_CACHE_DIR": "", **env},
        timeout=120,
    )
    return set(proc.stdout.split())


def test_compile_without_pycc_falls_back_to_numbas_cache(aot_env, tmp_path):
    """The day numba.pycc is gone: ``ident compile`` warns, builds no extension, fills numba's
    cache (here: the run's, already filled) and exits 0; the kernels then run JIT."""
    cache = _broken_copy(aot_env, tmp_path)
    folder = cache / "kernels" / aot.key()[:24]
    for file in folder.glob("ident_aot_kernels*"):
        file.unlink()
    (folder / aot.MANIFEST).unlink()
    script = tmp_path / "no_pycc.py"
    script.write_text(
        "import sys\nsys.modules['numba.pycc'] = None  # import numba.pycc: ImportError\n"
        "from ident.cli import main\nsys.argv = ['ident', 'compile', '--only', 'identify']\n"
        "main()\n"
    )
    proc = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), "IDENT_CACHE_DIR": str(cache)},
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    warnings = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(warnings) == 1, proc.stderr
    assert warnings[0].startswith("warning: cannot compile the kernels ahead of time: ")
    assert warnings[0].endswith("the identification kernels run JIT-compiled from numba's cache")
    assert not list(folder.glob("ident_aot_kernels*"))
    assert "identify" in _warmed({"IDENT_CACHE_DIR": str(cache)})


def test_compile_is_up_to_date_then_refuses_without_a_cache(aot_env):
    """A second ``ident compile`` does nothing; with the cache off it says why (exit 1)."""
    again = _cli(["compile", "--only", "identify"], aot_env)
    assert again.returncode == 0 and again.stdout.startswith("up to date: ")
    unknown = _cli(["compile", "--only", "everything"], aot_env)
    assert unknown.returncode == 1
    assert unknown.stderr.strip() == "error: --only everything: expected one of identify, simulate"
    off = _cli(["compile"], {**aot_env, "IDENT_NO_CACHE": "1"})
    assert off.returncode == 1
    assert off.stderr.strip().splitlines() == [
        "error: the cache is off (IDENT_NO_CACHE): nowhere to keep compiled kernels"
    ]
