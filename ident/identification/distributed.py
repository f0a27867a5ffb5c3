"""Batch identification over many logs on a Dask cluster: :func:`identify_on_cluster`.

The batch methods are a map-reduce (:mod:`ident.identification.summary`): every log is read
and accumulated by a worker (one task per log, :func:`~ident.identification.summary.summarize_log`,
the function one process runs), the summaries are merged by a binary tree of merge tasks on
the cluster (:func:`~ident.identification.summary.pairwise_tree`, the pairing one process
uses), and the merged accumulation comes back to solve once
(:func:`~ident.identification.batch.solve_summary`, the cvxpy fit of ``constrained`` too).
What travels back per log is an accumulation of ``g (c + 1)^2`` floats, whatever the log's
length; the rows never leave the worker that made them. With the same numerical libraries on
the workers the estimate is the one of :func:`~ident.identification.identify` bit for bit
(the merge order is fixed, not the order in which tasks finish).

Every task is pure (a log path in, a summary out) and has a key of its own, so the scheduler
reruns the tasks of a worker that is lost (and ``retries`` more on errors). Recursive methods
run sample by sample through the logs in order and are refused.

:mod:`distributed` is imported on first use only.

Examples
--------
>>> from ident.identification.distributed import connect, identify_on_cluster  # doctest: +SKIP
>>> with connect("local:2") as client:                                         # doctest: +SKIP
...     est = identify_on_cluster(["a.mcap", "s3://fleet/b.mcap"], robot, client=client)
"""

from __future__ import annotations

import itertools
import os
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from typing import Any, NamedTuple

from ident.errors import ClusterError, InputError, LogError, RobotError
from ident.estimation.estimate import Estimate
from ident.identification import uncertainty
from ident.identification.batch import solve_summary
from ident.identification.blocks import BlockRows
from ident.identification.methods import method_named
from ident.identification.plan import IdentifyConfig, Plan, make_plan
from ident.identification.rows import check_log
from ident.identification.selection import (
    SelectionRows,
    choose,
    selection_rows,
    selects,
    weighted,
    with_selection,
)
from ident.identification.summary import LogSummary, merge_summaries, pairwise_tree, summarize_log
from ident.identification.validation import Validated, Validation, assess, with_validation
from ident.robot import Robot

LOCAL = "local"
RETRIES = 2
"""Reruns of a task that raised (a lost worker's tasks are rerun by the scheduler anyway)."""
LOCAL_WORKER_CONFIG = {
    # No dashboard, so no use for the statistical profiler: its 10 ms samples take the GIL.
    "distributed.worker.profile.enabled": False,
    # The nanny's MALLOC_TRIM_THRESHOLD_ turns off glibc's adaptive mmap threshold: every
    # chunk-sized temporary is then mmapped and unmapped, about 2x slower rows here.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    # One thread per worker (as the nanny sets for BLAS and OpenMP): the logs are the
    # parallelism, not the kernels.
    "distributed.nanny.pre-spawn-environ.NUMBA_NUM_THREADS": 1,
}
"""Dask settings of the workers of ``local[:N]`` (:func:`connect`)."""


class ClusterAddress(NamedTuple):
    """Where to run: a running scheduler, or a local cluster started for the run.

    Attributes
    ----------
    scheduler : str or None
        ``tcp://host:port`` (any Dask address with a protocol); None for a local cluster.
    n_workers : int or None
        Worker processes of the local cluster.
    """

    scheduler: str | None
    n_workers: int | None = None

    @classmethod
    def parse(cls, text: str) -> ClusterAddress:
        """``tcp://host:port``, or ``local`` / ``local:N`` (N worker processes; default: cores).

        Raises
        ------
        InputError
            On anything else.
        """
        text = str(text).strip()
        if text == LOCAL or text.startswith(f"{LOCAL}:"):
            count = text[len(LOCAL) + 1 :] or str(os.cpu_count() or 1)
            if not count.isdigit() or int(count) < 1:
                raise InputError(f"a local cluster needs a number of workers >= 1, got {text!r}")
            return cls(None, int(count))
        scheme, sep, rest = text.partition("://")
        if not sep or not scheme.isalpha() or not rest:
            raise InputError(
                f"a cluster is tcp://HOST:PORT (a Dask scheduler) or local[:N], got {text!r}"
            )
        return cls(text)


class _Context(NamedTuple):
    """What every task of a run needs besides its log (one task holds it, the others read it)."""

    robot: Robot
    plan: Plan


def check_batch(config: IdentifyConfig) -> None:
    """Refuse a recursive method (it runs through the logs in order) before any connection.

    Raises
    ------
    InputError
    """
    method = method_named(config.method)
    if method.recursive:
        raise InputError(
            f"method {method.name!r} is recursive: it runs sample by sample through the logs in "
            "order, which does not split over a cluster; use a batch method (ols, wls, "
            "constrained) or run without a cluster"
        )
    if method.passes:
        raise InputError(
            f"method {method.name!r} makes several passes over the logs, each reweighting the "
            "rows by the last fit: it runs in one process; run without a cluster"
        )
    if config.log_gravity:
        raise InputError(
            "a gravity vector per log (log_gravity) runs in one process only: run without a cluster"
        )


@contextmanager
def connect(address: str | ClusterAddress, *, timeout: float = 60.0) -> Iterator[Any]:
    """A :class:`distributed.Client` of ``address``, closed (with its local cluster) at exit.

    The cluster must have at least one worker within ``timeout`` s, and every worker must have
    ``ident`` installed (the tasks are its functions).

    Raises
    ------
    InputError
        When the scheduler cannot be reached, no worker joins, or a worker lacks ``ident``.
    """
    import dask
    import distributed

    if not isinstance(address, ClusterAddress):
        address = ClusterAddress.parse(address)
    cluster = None
    try:
        if address.scheduler is None:
            with dask.config.set(LOCAL_WORKER_CONFIG):
                cluster = distributed.LocalCluster(
                    n_workers=address.n_workers, threads_per_worker=1, processes=True,
                    dashboard_address=":0", silence_logs=50,
                )  # fmt: skip
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(address.scheduler, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise InputError(f"cannot reach the Dask scheduler at {address.scheduler}: {exc}") from None
    try:
        _check_workers(client, address, timeout)
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _check_workers(client: Any, address: ClusterAddress, timeout: float) -> None:
    where = f"the scheduler at {address.scheduler}" if address.scheduler else "the local cluster"
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise InputError(f"no Dask worker joined {where} in {timeout:g} s") from None
    versions = client.get_versions(packages=["ident"])["workers"]
    lacking = sorted(w for w, v in versions.items() if not v.get("packages", {}).get("ident"))
    if lacking:
        raise InputError(
            f"the Dask workers {lacking} do not have ident installed: install the project "
            "(pip install 'ident[cluster]') on every worker"
        )


def identify_on_cluster(
    sources: Sequence[str | os.PathLike],
    robot: Robot,
    config: IdentifyConfig | None = None,
    *,
    client: Any,
    progress: Callable[[int, int], None] | None = None,
    retries: int = RETRIES,
    mappings: Sequence[Any] | None = None,
    **choices: Any,
) -> Estimate:
    """Identify the base parameters of ``robot`` from logs read by the workers of ``client``.

    Parameters
    ----------
    sources : sequence of str or path-like
        Logs the workers can read: paths (made absolute here; shared storage for a remote
        cluster) or URLs (``s3://...``, :func:`~ident.ingest.read_log`).
    robot : Robot
    config : IdentifyConfig, optional
        As for :func:`~ident.identification.identify` (keyword arguments override its fields);
        its ``progress`` is not used, see ``progress``.
    client : distributed.Client
        E.g. from :func:`connect`.
    progress : callable, optional
        ``progress(tasks_done, tasks_total)`` as the cluster finishes the tasks (one per log,
        then ``n - 1`` merges).
    retries : int
        Reruns of a task that raised.
    mappings : sequence of LogMapping, optional
        Where the roles are in each log (:class:`~ident.ingest.LogMapping`, one per source);
        default: the readers' own detection.

    Raises
    ------
    InputError
        For a recursive method.
    LogError
        When a worker cannot read a log (the message names the worker and the log).
    NotExcitedError
        As :func:`~ident.identification.identify`.
    """
    config = replace(config, **choices) if config is not None else IdentifyConfig(**choices)
    check_batch(config)
    if not sources:
        raise InputError("identify needs at least one log")
    plan = make_plan(robot, config)
    started = time.perf_counter()
    if mappings is not None and len(mappings) != len(sources):
        raise InputError(f"{len(mappings)} mappings for {len(sources)} logs")
    maps = list(mappings) if mappings is not None else [None] * len(sources)
    selection = None
    if selects(config.select, plan.spec):
        rows = _map_reduce(client, _selection_rows, SelectionRows.merged, sources, maps,
                           _Context(robot, plan), "ident-select", progress, retries)  # fmt: skip
        selection = choose(rows, plan.problem, plan.spec, weighted=weighted(plan))
        if selection is not None:
            config = replace(config, spec=selection.choice.spec(plan.spec))
            plan = make_plan(robot, config)
    jackknife = None
    if selects(config.select, plan.spec) and uncertainty.applies(plan):
        blocks = _map_reduce(client, _jackknife_rows, BlockRows.merged, sources, maps,
                             _Context(robot, plan), "ident-blocks", progress, retries)  # fmt: skip
        jackknife = uncertainty.covariance(blocks, plan.problem, weighted=weighted(plan))
    summary = _map_reduce(client, _summarize, merge_summaries, sources, maps,
                          _Context(robot, plan), "ident", progress, retries)  # fmt: skip
    estimate = with_selection(solve_summary(robot, config, plan, summary, started), selection)
    return uncertainty.with_uncertainty(estimate, jackknife)


def _map_reduce(
    client: Any,
    task: Callable[..., Any],
    merge_two: Callable[[Any, Any], Any],
    sources: Sequence[str | os.PathLike],
    maps: Sequence[Any],
    context_value: _Context,
    prefix: str,
    progress: Callable[[int, int], None] | None,
    retries: int,
) -> Any:
    """``task(source, context, mapping)`` per log on the workers, merged as the fixed tree."""
    token = uuid.uuid4().hex[:12]
    context = client.submit(_same, context_value, key=f"{prefix}-plan-{token}", pure=False)
    logs = [
        client.submit(task, _located(source), context, mapping,
                      key=f"{prefix}-log-{token}-{i}", retries=retries, pure=False)
        for i, (source, mapping) in enumerate(zip(sources, maps, strict=True))
    ]  # fmt: skip
    count = itertools.count()
    merges: list[Any] = []

    def merge(first: Any, second: Any) -> Any:
        merges.append(client.submit(merge_two, first, second, retries=retries, pure=False,
                                    key=f"{prefix}-merge-{token}-{next(count)}"))  # fmt: skip
        return merges[-1]

    root = pairwise_tree(logs, merge)
    return _gather(client, root, [*logs, *merges], progress, also=[context])


def validate_on_cluster(
    estimate: Estimate,
    robot: Robot,
    source: str | os.PathLike,
    *,
    client: Any,
    name: str,
    keep_prediction: bool = False,
    retries: int = RETRIES,
    mapping: Any = None,
) -> Validated:
    """:func:`~ident.identification.validate` with the held-out log read by a worker.

    The worker returns the validation summary (RMS of the prediction error per group, a few
    numbers), and the prediction itself (the log's rows) only with ``keep_prediction`` (for
    report figures); otherwise ``validation.prediction`` is None.
    """
    future = client.submit(_assess, estimate, robot, _located(source), name, keep_prediction,
                           mapping,
                           key=f"ident-validate-{uuid.uuid4().hex[:12]}", retries=retries,
                           pure=False)  # fmt: skip
    validation = _gather(client, future, [future], None)
    return with_validation(estimate, validation)


def _gather(client: Any, root: Any, tasks: list, progress, also: Sequence = ()) -> Any:
    """The result of ``root`` once ``tasks`` are done (``progress`` told of each); the first
    task's error raised, the cluster's own failures as :class:`ClusterError`; every future of
    the run (``also`` too) released at the end."""
    from distributed import CancelledError, KilledWorker, as_completed

    try:
        for done, future in enumerate(as_completed(tasks), 1):
            if future.status != "finished":
                future.result()  # raises the task's exception
            if progress is not None:
                progress(done, len(tasks))
        return root.result()
    except KilledWorker as exc:
        raise ClusterError(
            f"the cluster lost the workers running a task too many times ({exc}); check the "
            "workers' memory and logs"
        ) from None
    except (CancelledError, OSError) as exc:
        raise ClusterError(f"the cluster stopped running the tasks ({exc!r})") from None
    finally:
        client.cancel([*tasks, *also])


def _located(source: str | os.PathLike) -> str:
    """A URL as it is, a path made absolute (the workers do not share the client's cwd)."""
    from ident.ingest.urls import is_url

    return source if is_url(source) else os.path.abspath(os.fspath(source))


def _same(value: Any) -> Any:
    return value


def _worker() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "(not on a worker)"


def _read(source: str, robot: Robot, mapping: Any = None):
    from ident.ingest import read_log

    try:
        if mapping is not None:
            return mapping.read(source, robot=robot)
        return read_log(source, robot=robot)
    except (LogError, OSError) as exc:
        raise LogError(f"worker {_worker()}: {exc}") from None


def _summarize(source: str, context: _Context, mapping: Any = None) -> LogSummary:
    """A worker's task: read one log and accumulate it (the same code as one process)."""
    log = _read(source, context.robot, mapping)
    try:
        return summarize_log(context.robot, context.plan, log)
    except (LogError, RobotError, InputError) as exc:  # say which of the fleet's logs
        raise type(exc)(f"{source}: {exc}") from None


def _selection_rows(source: str, context: _Context, mapping: Any = None) -> SelectionRows:
    """A worker's task: read one log and accumulate its rows for the model selection."""
    return _per_log(
        source,
        context,
        mapping,
        lambda robot, log, plan: selection_rows(robot, log, plan.problem, plan.spec),
    )


def _jackknife_rows(source: str, context: _Context, mapping: Any = None) -> BlockRows:
    """A worker's task: read one log and accumulate its rows per jackknife block."""
    return _per_log(
        source,
        context,
        mapping,
        lambda robot, log, plan: uncertainty.jackknife_rows(robot, log, plan.problem, plan.spec),
    )


def _per_log(source: str, context: _Context, mapping: Any, accumulate: Callable) -> Any:
    """Read one log, check it for the plan's rows, ``accumulate(robot, log, plan)``; errors
    name the log."""
    log = _read(source, context.robot, mapping)
    try:
        log = check_log(context.robot, log, context.plan.spec)
        return accumulate(context.robot, log, context.plan)
    except (LogError, RobotError, InputError) as exc:  # say which of the fleet's logs
        raise type(exc)(f"{source}: {exc}") from None


def _assess(
    estimate: Estimate, robot: Robot, source: str, name: str, keep: bool, mapping: Any = None
) -> Validation:
    """A worker's task: the prediction of a held-out log under ``estimate``, summarized."""
    validation = assess(estimate, robot, _read(source, robot, mapping), name=name)
    return validation if keep else Validation(None, validation.summary)
