"""``ident compile``: the kernels of ``ident identify`` compiled ahead of time, once."""

from __future__ import annotations

import typer

from ident.cli.app import app


@app.command("compile")
def compile_command(
    force: bool = typer.Option(False, help="Compile again even if the extension is current."),
    quiet: bool = typer.Option(False, help="Print nothing on success."),
) -> None:
    """Compile the identification kernels into the user's cache (needs a C compiler).

    Then a command that reads an MCAP log and fits runs them without importing numba (about
    0.5 s less per process). Without it, or after the kernel sources change, they run
    JIT-compiled by numba as before, with the same results.
    """
    from ident._kernels.build import build

    result = build(force=force)
    if quiet:
        return
    if result.compiled:
        typer.echo(
            f"compiled {len(result.exports)} kernels ahead of time in {result.seconds:.1f} s: "
            f"{result.library}"
        )
    else:
        typer.echo(f"up to date: {result.library}")
