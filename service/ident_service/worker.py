"""What a worker process runs for one estimation job: the library, nothing else.

:func:`run_job` never raises for bad input: library errors become a ``failed`` outcome with
the message, so the job table always learns why.
"""

from __future__ import annotations

import datetime as dt
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from ident.errors import IdentError
from ident.identification.words import SELECT_NONE
from ident_service.progress import write_progress
from ident_service.redact import scrub_paths


def row_spec(words: dict[str, Any]) -> Any:
    """The :class:`~ident.identification.RowSpec` of a request's (or job's) row words.

    The one reading of ``form``, ``filter``, ``zero_phase``, ``model``, ``bias``, ``trim``,
    ``friction``, ``armature``, ``resample``, ``max_gap`` and ``static_threshold`` (absent
    words: the defaults of the one table, as ``RowSpec.parse``'s): ``POST /estimates`` calls
    it before queueing a job (what it refuses is a 422 then), the worker to run it.

    Raises
    ------
    InputError
        As :meth:`RowSpec.parse` (e.g. friction or armature with the wrench model).
    """
    from ident.identification import RowSpec

    return RowSpec.parse(
        words.get("filter"),
        form=words.get("form"),
        zero_phase=bool(words.get("zero_phase")),
        model=words.get("model", "wrench"),
        bias=bool(words.get("bias")),
        trim=words.get("trim"),
        friction=words.get("friction"),
        armature=words.get("armature"),  # None: the model's default
        resample=words.get("resample"),
        max_gap=words.get("max_gap"),
        static_threshold=words.get("static_threshold"),
    )


def _estimate(spec: dict[str, Any], client: Any = None) -> tuple[dict[str, Any], list[str]]:
    from ident.identification import IdentifyConfig, identify, validate
    from ident.robot import nominal_or_raise
    from ident_service.mapping import mounted
    from ident_service.robots import build_robot

    robot = mounted(build_robot(spec["robot"]), spec.get("mount") or {})
    config = IdentifyConfig(
        method=spec["method"],
        spec=row_spec(spec),
        known=spec.get("known") or None,
        physical=bool(spec.get("physical")),
        prior=nominal_or_raise(robot) if spec.get("prior") == "nominal" else None,
        options=spec.get("options") or None,
        robot_spec=spec["robot"]["id"],
        log_names=[entry["id"] for entry in spec["logs"]],
        log_gravity=spec.get("log_gravity"),
        select=spec.get("select", SELECT_NONE),  # jobs queued before select: as they were
    )
    progress = spec.get("progress_path")
    if client is None:
        logs = [_read(entry, robot) for entry in spec["logs"]]
        write_progress(progress, "fitting", 0.4)
        estimate = identify(logs, robot, config)
    else:  # on a Dask cluster: the logs are read and accumulated by its workers
        from ident.identification.distributed import identify_on_cluster

        paths = [entry["path"] for entry in spec["logs"]]
        mappings = [_mapping(entry) for entry in spec["logs"]]
        write_progress(progress, "fitting", 0.1)
        estimate = identify_on_cluster(paths, robot, config, client=client, mappings=mappings)
        logs = None
    from ident.identification.provenance import record_inputs  # the logs' mappings, the mount

    estimate = record_inputs(
        estimate,
        mapping=[_mapping(entry).words for entry in spec["logs"]],
        mount=spec.get("mount") or {},
    )
    validation = None
    if spec.get("validate"):  # as `ident identify --validate`: the summary joins the estimate
        write_progress(progress, "validating", 0.7)
        held_out = _read(spec["validate"], robot)
        estimate, validation = validate(estimate, robot, held_out, name=spec["validate"]["id"])
    figures: list[str] = []
    if spec.get("report") and spec.get("figures_dir"):
        write_progress(progress, "report", 0.85)
        try:  # the figures are a view of the estimate: failing to draw them must not lose it
            # as `ident identify --report`: measured vs predicted on the held-out log, else on
            # the first log of the fit
            first = None
            if validation is None:
                first = logs[0] if logs else _read(spec["logs"][0], robot)
            figures = _figures(estimate, robot, validation, first, Path(spec["figures_dir"]))
        except Exception as exc:
            print(f"job {spec.get('job_id')}: no report figures: {exc!r}", file=sys.stderr)
    return estimate.to_dict(), figures


def _mapping(entry: dict[str, Any]):
    """The mapping of a job entry's log (columns, topics, time source)."""
    from ident.ingest import LogMapping

    return LogMapping.from_words(entry.get("mapping"))


def _read(entry: dict[str, Any], robot):
    """The log of a job entry, read under its mapping."""
    return _mapping(entry).read(Path(entry["path"]), robot=robot)


def _figures(estimate, robot, validation, fit_log, folder: Path) -> list[str]:
    from ident.report.identification import identification_report

    paths = identification_report(estimate, robot, folder, validation=validation, fit_log=fit_log)
    return sorted(Path(p).name for p in paths if str(p).endswith(".png"))


def _scrub(message: str, spec: dict[str, Any]) -> str:
    """Server paths in a message replaced by what the user knows (log ids, robot ids)."""
    entries = [*spec.get("logs", ()), *([spec["validate"]] if spec.get("validate") else [])]
    for entry in entries:
        message = message.replace(entry["path"], f"log {entry['id']}")
        message = message.replace(Path(entry["path"]).name, f"log {entry['id']}")
    robot = spec.get("robot", {})
    if robot.get("path"):
        message = message.replace(robot["path"], f"robot {robot['id']}")
    if spec.get("figures_dir"):
        message = message.replace(spec["figures_dir"], "<report folder>")
    return message


def _test_hook(hook: str | None) -> None:
    """Only with ``IDENT_TEST_HOOKS``: crash (``exit``) or stall the worker, for a time
    (``sleep:SECONDS``) or until a file exists (``wait:PATH``, at most 10 minutes)."""
    if hook == "exit":
        os._exit(3)
    if hook and hook.startswith("sleep:"):
        time.sleep(float(hook.split(":", 1)[1]))
    if hook and hook.startswith("wait:"):
        gate, deadline = Path(hook.split(":", 1)[1]), time.monotonic() + 600.0
        while not gate.exists() and time.monotonic() < deadline:
            time.sleep(0.05)


def run_job(spec: dict[str, Any], client: Any = None) -> dict[str, Any]:
    """Run one job; returns ``{"status": "done"|"failed", ...}``.

    With a :class:`distributed.Client`, the logs are read and accumulated by the cluster's
    workers (:func:`~ident.identification.distributed.identify_on_cluster`).
    """
    started = dt.datetime.now(dt.UTC)
    t0 = time.perf_counter()
    write_progress(spec.get("progress_path"), "reading", 0.05)  # a few records per job, no more
    _test_hook(spec.get("test_hook"))
    try:
        estimate, figures = _estimate(spec, client)
        outcome = {"status": "done", "estimate": estimate, "figures": figures}
    except IdentError as exc:
        outcome = {"status": "failed", "error": str(exc), "error_type": type(exc).__name__}
    except MemoryError:
        outcome = {"status": "failed", "error": "out of memory", "error_type": "MemoryError"}
    except Exception as exc:  # a library bug: keep the traceback's last lines for the operator
        tail = "".join(traceback.format_exception(exc)[-3:])
        outcome = {
            "status": "failed",
            "error": f"internal error: {exc!r}\n{tail}",
            "error_type": "InternalError",
        }
    if "error" in outcome:
        outcome["error"] = scrub_paths(_scrub(outcome["error"], spec))  # library paths too
    outcome["started_at"] = started
    outcome["duration_s"] = time.perf_counter() - t0
    return outcome
