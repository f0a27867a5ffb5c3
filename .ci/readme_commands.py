"""Run the README's "Command line" commands, as a user who installed the wheel would.

Usage: python readme_commands.py README.md

Run in a folder where ``ident examples examples/`` wrote the sample logs, with the installed
``ident`` first on PATH. ``datasets/logs/`` in a command becomes ``examples/`` (the README says
so). A command is skipped only when it needs what a fresh machine does not have, for the reason
printed; every other one must exit 0. Prints one line per command with its wall time.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

#: a word in the command -> why it does not run here
NEEDS = {
    "--cluster": "a Dask scheduler and s3 credentials",
    "ident serve": "a long-running server (the smoke test starts one itself)",
}


def commands(readme: str) -> list[str]:
    """The commands of the first ``sh`` block under ``## Command line`` (continuations joined,
    comments dropped)."""
    section = readme.split("\n## Command line\n", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, re.S)
    if block is None:
        raise SystemExit("README.md: no sh block under '## Command line'")
    text = block.group(1).replace("\\\n", " ")
    lines = [re.sub(r"\s+#.*$", "", line).strip() for line in text.splitlines()]
    return [line for line in lines if line and not line.startswith("#")]


def main() -> None:
    found = commands(Path(sys.argv[1]).read_text(encoding="utf-8"))
    if len(found) < 10:
        raise SystemExit(f"README.md: only {len(found)} commands under '## Command line'")
    for command in found:
        skip = next((why for word, why in NEEDS.items() if word in command), None)
        if skip:
            print(f"skip  {command}  (needs {skip})", flush=True)
            continue
        run = command.replace("datasets/logs/", "examples/")
        start = time.perf_counter()
        proc = subprocess.run(["bash", "-c", run], capture_output=True, text=True)
        seconds = time.perf_counter() - start
        if proc.returncode != 0:
            raise SystemExit(
                f"README command failed (exit {proc.returncode}): {run}\n{proc.stderr[-3000:]}"
            )
        print(f"ok    {run}  ({seconds:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
