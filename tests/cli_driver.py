"""A fork server for CLI calls in tests: imports the CLI once, then runs each call it is sent
in a process of its own (``os.fork``), like the console script: ``ident.cli.main()`` with
``sys.argv`` set, its own exit code, stdout and stderr (file descriptors 1 and 2), peak memory
(``wait4``) and wall time. Started by :mod:`tests.cli_runs`, one per test process.

Protocol: one JSON request per line on stdin (``args``, ``env``, ``cwd``, ``timeout``), one
JSON answer per line on the original stdout (``code``, ``stdout``, ``stderr``, ``seconds``,
``peak_rss_mb``, ``timed_out``). Anything else the server itself prints goes to /dev/null.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import time
import traceback


def _warm_up(folder: str) -> None:
    """Imports and first calls in the server, so that each forked call starts warm.

    The calls go the commands' usual paths on the bundled planar-arm log (their lazy imports,
    the compiled readers, typer's command tree) and fail before any output; ``folder`` is a
    scratch folder.
    """
    import ident.cli
    import ident.estimation  # the lazy imports of the commands, once
    import ident.feedforward
    import ident.identification
    import ident.ingest
    import ident.report.identification
    import ident.robot.urdf
    from ident.robot import datasets_dir, planar3

    logs = datasets_dir() / "logs"
    for name in ("planar3_excitation.mcap", "planar3_excitation.csv"):
        ident.ingest.read_log(logs / name, robot=planar3())
        ident.ingest.inspect_file(logs / name)
    mcap = str(logs / "planar3_excitation.mcap")
    out = os.path.join(folder, "out")
    calls = [  # each fails once its command has read its input: no parallel kernel runs here
        # (GNU OpenMP's threads, once started, would make every fork unsafe)
        ["identify", mcap, "--robot", "no-such-robot", "--out", out],
        ["feedforward", os.path.join(folder, "none.json"), "--robot", "planar3", "--out", out],
        ["inspect", str(logs / "planar3_excitation.csv")],
        ["excite", "--robot", "panda", "--model", "none", "--out", out],
    ]
    for args in calls:
        sys.argv = ["ident", *args]
        try:
            ident.cli.main()
        except SystemExit:
            pass
    from numba.np.ufunc import parallel

    if parallel._is_initialized:
        raise RuntimeError("a warm-up call started numba's threads: forks would be unsafe")


def _child(request: dict, out: int, err: int) -> None:
    """In the forked process: become the CLI call and exit with its code."""
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(out, 1)
    os.dup2(err, 2)
    os.environ.clear()
    os.environ.update(request["env"])
    os.chdir(request["cwd"])
    sys.argv = ["ident", *request["args"]]
    code = 0
    try:
        import ident.cli

        ident.cli.main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        traceback.print_exc()
        code = 99
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _run(request: dict) -> dict:
    fd_out, name_out = tempfile.mkstemp()
    fd_err, name_err = tempfile.mkstemp()
    sys.stdout.flush()  # nothing of the server's buffers into the child's files
    sys.stderr.flush()
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        _child(request, fd_out, fd_err)
    deadline = t0 + float(request["timeout"])
    timed_out = False
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            break
        if time.perf_counter() > deadline and not timed_out:
            os.kill(pid, signal.SIGKILL)
            timed_out = True
        time.sleep(0.002)
    seconds = time.perf_counter() - t0
    texts = []
    for fd, name in ((fd_out, name_out), (fd_err, name_err)):
        os.close(fd)
        with open(name, encoding="utf-8", errors="replace") as fh:
            texts.append(fh.read())
        os.unlink(name)
    return {
        "code": os.waitstatus_to_exitcode(status),
        "stdout": texts[0],
        "stderr": texts[1],
        "seconds": seconds,
        "peak_rss_mb": usage.ru_maxrss / 1024,
        "timed_out": timed_out,
    }


def main() -> None:
    answers = os.fdopen(os.dup(1), "w", encoding="utf-8")
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    with tempfile.TemporaryDirectory() as folder:
        _warm_up(folder)
    answers.write(json.dumps({"ready": True}) + "\n")
    answers.flush()
    for line in sys.stdin:
        answers.write(json.dumps(_run(json.loads(line))) + "\n")
        answers.flush()


if __name__ == "__main__":
    main()
