"""``ident compile``: every kernel the commands use, compiled once into the user's cache.

Also the table of which kernel groups (:data:`ident._kernels.jit.GROUPS`) each command uses,
for ``--only`` and for the estimate of the first-compile notice (:func:`first_compile_notice`).
"""

from __future__ import annotations

import shutil
import sys
import time

import typer

from ident.cli.app import app
from ident.errors import InputError, KernelBuildError

#: the kernel groups of each command (the others: none, or ``identify``'s)
COMMAND_GROUPS: dict[str, tuple[str, ...]] = {
    "simulate": ("simulate", "identify"),
    "reproduce-paper": ("simulate",),
}
DEFAULT_GROUPS = ("identify",)
#: CPU seconds of building the ahead-of-time extension (numba.pycc and the C compiler)
AOT_SECONDS = 40.0
NOTICE = "compiling kernels for first use (about {seconds} s); ident compile does this once"


@app.command("compile")
def compile_command(
    force: bool = typer.Option(False, help="Compile again even if everything is current."),
    quiet: bool = typer.Option(False, help="Print nothing on success."),
    only: list[str] = typer.Option(
        None,
        "--only",
        help="Compile only this group: identify (the log decoders, filters, regressors and "
        "estimators of identify, predict, feedforward, excite), simulate (the closed loop of "
        "simulate and reproduce-paper). Repeatable; default: all.",
    ),
) -> None:
    """Compile the kernels of every command into the user's cache, so that none compiles later.

    The identification kernels ahead of time into a Python extension (needs a C compiler;
    without one, or without numba.pycc, they run from numba's cache instead), and every kernel
    into numba's on-disk cache. Without it the first run of a command compiles what it uses
    (minutes for the simulator) and says so. See docs/kernels.md.
    """
    from ident._kernels import aot, jit, warm
    from ident._kernels.build import lock

    groups = list(dict.fromkeys(only or warm.RECIPES))
    unknown = [name for name in groups if name not in warm.RECIPES]
    if unknown:
        raise InputError(f"--only {unknown[0]}: expected one of {', '.join(warm.RECIPES)}")
    where = aot.folder()
    if where is None:
        raise KernelBuildError(
            "the cache is off (IDENT_NO_CACHE): nowhere to keep compiled kernels"
        )
    say = (lambda text: None) if quiet else (lambda text: typer.echo(text))
    where.mkdir(parents=True, exist_ok=True)
    with lock(where / ".compile.lock"):  # one at a time: numba's cache index is not locked
        build_aot = "identify" in groups and (force or not _extension_current())
        todo = [name for name in groups if force or name not in jit.warmed()]
        if not build_aot and not todo:
            say(f"up to date: {where}")
            return
        guess = AOT_SECONDS * build_aot + sum(jit.GROUPS[name].seconds for name in todo)
        say(f"compiling kernels ({', '.join(groups)}; about {_rounded(guess)} s) into {where}")
        start = time.perf_counter()
        if build_aot:
            _build_extension(say, force)
        warm.run(todo, lambda name, s: say(f"  {name}: {jit.GROUPS[name].what} in {s:.1f} s"))
        _remove_stale(where)
    say(f"compiled in {time.perf_counter() - start:.0f} s")


def _extension_current() -> bool:
    from ident._kernels import aot

    try:
        aot.manifest(aot.folder())
        return True
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _build_extension(say, force: bool) -> None:
    """The extension, or a warning that the kernels run from numba's cache instead."""
    from ident._kernels.build import build

    try:
        result = build(force=force)
    except KernelBuildError as exc:
        print(
            f"warning: {exc}; the identification kernels run JIT-compiled from numba's cache",
            file=sys.stderr,
        )
        return
    say(
        f"  identify: {len(result.exports)} kernels ahead of time in {result.seconds:.1f} s "
        f"({result.library.name})"
    )


def _remove_stale(where) -> None:
    """numba caches of other kernel sources beside the current one (after an edit)."""
    from ident._kernels import jit

    current = jit.folder()
    for other in where.glob("numba-*"):
        if other != current and other.is_dir():
            shutil.rmtree(other, ignore_errors=True)


def _rounded(seconds: float) -> int:
    step = 5 if seconds < 60 else 10
    return max(step, round(seconds / step) * step)


def first_compile_notice(argv: list[str]) -> None:
    """Print :data:`NOTICE` on stderr before the first compilation of this process (the command
    is the first word of ``argv``; ``ident compile`` prints its own progress)."""
    from ident._kernels import jit

    command = next((word for word in argv if not word.startswith("-")), "")
    if command == "compile":
        return

    def notice(event: jit.FirstCompile) -> None:
        print(NOTICE.format(seconds=_rounded(event.seconds)), file=sys.stderr, flush=True)

    jit.on_first_compile(notice, COMMAND_GROUPS.get(command, DEFAULT_GROUPS))
