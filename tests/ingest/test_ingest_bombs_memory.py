"""Decompression bombs through the CLI: peak memory bounded, one ``error:`` line, within seconds.

Each command runs in a child process whose peak RSS is measured (``getrusage(RUSAGE_CHILDREN)``
in a runner between this test and the child), against the same command on an empty ``.mcap``
file (which fails right after the imports): the bound is 500 MB above that idle peak. Before
the bounded decompression, the 6 GiB zstd bomb (about 200 KB on disk) took ``ident inspect``
and ``ident identify`` to more than 2.2 GB (the size check ran after decompressing) and the
lz4 bomb likewise. Run with ``-s`` to print the measured figures.
"""

from __future__ import annotations

import pytest

from ident.limits import DEFAULT_LIMITS, GiB, MiB
from tests.ingest import bombs

pytestmark = pytest.mark.slow
BOUND_MB = 500.0  # above idle; the bounded reader stays under ~200 MB (measured 0-180 MB)
SECONDS = 60.0  # measured 3-10 s on a loaded 2-core machine, mostly imports


@pytest.fixture(scope="module")
def bomb_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bombs")
    six_gb = bombs.zstd_zeros(6 * GiB)  # ~200 KB, its frame header says 6 GiB
    files = {
        "empty": folder / "empty.mcap",
        "zstd-6GiB-claims-1MiB": bombs.mcap_with_chunks(
            folder / "zstd_lie.mcap", [bombs.chunk_record("zstd", six_gb, 1 * MiB)]
        ),
        "zstd-6GiB-claims-6GiB": bombs.mcap_with_chunks(
            folder / "zstd_honest.mcap", [bombs.chunk_record("zstd", six_gb, 6 * GiB)]
        ),
        "lz4-2GiB-claims-1MiB": bombs.lying_lz4_bomb(folder / "lz4_lie.mcap", 2 * GiB),
        "zeros-at-max_chunk_bytes": bombs.honest_zstd_bomb(
            folder / "zeros.mcap", DEFAULT_LIMITS.max_chunk_bytes
        ),
        "valid-messages-40-chunks": bombs.valid_chunks_bomb(folder / "valid.mcap", 40),
    }
    files["empty"].write_bytes(b"")
    return files


COMMANDS = {
    "inspect": lambda path, out: ["inspect", str(path)],
    "identify": lambda path, out: ["identify", str(path), "--robot", "planar3", "--out", out],
}


@pytest.fixture(scope="module")
def idle_mb(bomb_files, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("out") / "estimate.json")
    return {
        name: bombs.cli_measured(*command(bomb_files["empty"], out)).peak_rss_mb
        for name, command in COMMANDS.items()
    }


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize(
    "bomb",
    [
        "zstd-6GiB-claims-1MiB",
        "zstd-6GiB-claims-6GiB",
        "lz4-2GiB-claims-1MiB",
        "zeros-at-max_chunk_bytes",
        "valid-messages-40-chunks",
    ],
)
def test_a_bomb_costs_bounded_memory_and_gives_one_error_line(
    bomb_files, idle_mb, tmp_path, command, bomb
):
    path = bomb_files[bomb]
    run = bombs.cli_measured(*COMMANDS[command](path, str(tmp_path / "e.json")))
    above = run.peak_rss_mb - idle_mb[command]
    print(
        f"\n{command} {bomb} ({path.stat().st_size} bytes): exit {run.returncode}, "
        f"{run.seconds:.1f} s, peak {run.peak_rss_mb:.0f} MB = idle + {above:.0f} MB"
    )
    assert not run.timed_out
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr
    lines = bombs.error_lines(run.stderr)
    assert len(lines) == 1, run.stderr
    assert above < BOUND_MB
    assert run.seconds < SECONDS
    assert (
        "refused" in run.stderr
        or "inflates to more than" in run.stderr
        or (
            "runs past the chunk's end" in run.stderr  # the zeros decompress, then fail as records
        )
    )
