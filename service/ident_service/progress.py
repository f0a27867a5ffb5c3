"""Progress of a job: a small JSON file next to the job's folder, written by its worker.

The worker writes it a few times per job (at each stage, never per sample), atomically (a
temporary file moved into place), so a reader sees one whole record or none. The file
(``Storage.progress_path``) sits beside the job's report folder, which keeps only the report's
files, in the data folder that a worker on a Dask cluster sees too.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

#: The stages of a job, in order; ``queued`` and ``done`` come from its status.
STAGES = ("queued", "reading", "fitting", "validating", "report", "done")


def write_progress(path: str | Path | None, stage: str, fraction: float) -> None:
    """Record in ``path`` that the job reached ``stage`` (``fraction`` of its work done).

    Never raises: progress is a hint, a job must not fail for it.
    """
    if path is None:
        return
    path = Path(path)
    record = {"stage": stage, "fraction": round(min(max(float(fraction), 0.0), 1.0), 3)}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_name(f".{path.name}.{os.getpid()}")
        part.write_text(json.dumps(record))
        os.replace(part, path)
    except OSError:
        pass


def clear_progress(path: Path) -> None:
    """Forget the progress of a job's earlier run (a re-run starts over)."""
    path.unlink(missing_ok=True)


def read_progress(path: Path) -> dict[str, Any] | None:
    """The last record the worker wrote, or None (none yet, or unreadable)."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("stage") not in STAGES:
        return None
    fraction = record.get("fraction")
    if not isinstance(fraction, int | float) or not 0.0 <= fraction <= 1.0:
        return None
    return {"stage": record["stage"], "fraction": float(fraction)}


def progress_of(status: str, path: Path) -> dict[str, Any]:
    """A job's ``{stage, fraction}``: ``queued`` 0 and ``done`` 1 by its status; otherwise
    the last stage its worker reached (where a failed, cancelled or interrupted job stopped)."""
    if status == "queued":
        return {"stage": "queued", "fraction": 0.0}
    if status == "done":
        return {"stage": "done", "fraction": 1.0}
    return read_progress(path) or {"stage": "queued", "fraction": 0.0}
