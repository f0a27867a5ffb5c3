"""Prometheus metrics of one service instance, served at ``GET /metrics``.

Every application has its own :class:`prometheus_client.CollectorRegistry` (an instance's
numbers, not a process-wide global), filled by :class:`MetricsMiddleware` (a pure ASGI
middleware: every HTTP request and websocket session, whatever route answers it) and, at each
scrape, by :class:`JobCollector` (the jobs table's counts by state, as the job runner keeps
them).

Metrics
-------
``ident_http_requests_total{method, route, status}``
    Requests answered; ``route`` is the route's path template (``/estimates/{job_id}``),
    ``unmatched`` for a path no route serves (so that the label set stays bounded).
``ident_http_request_duration_seconds{method, route}``
    Histogram of the time from the request's start to the end of its response.
``ident_http_request_bytes_total{route}``
    Request body bytes received (uploads: the bytes ingested).
``ident_stream_sessions_open`` / ``ident_stream_sessions_opened_total``
    Websocket sessions open now / opened since start.
``ident_jobs{state}``, ``ident_job_queue_depth``
    Estimation jobs by state (all owners of the database) and the jobs waiting for a worker.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

from fastapi import APIRouter, Request, Response
from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
)
from prometheus_client.core import GaugeMetricFamily
from starlette.types import ASGIApp, Message, Receive, Scope, Send

UNMATCHED = "unmatched"
#: latency buckets, s: a health check's milliseconds to an upload's seconds
BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0)


class ServiceMetrics:
    """The metrics of one application (see the module docstring), in their own registry."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        self.requests = Counter(
            "ident_http_requests_total",
            "HTTP requests answered, by method, route template and status.",
            ("method", "route", "status"),
            registry=self.registry,
        )
        self.latency = Histogram(
            "ident_http_request_duration_seconds",
            "Time from an HTTP request's start to the end of its response, s.",
            ("method", "route"),
            buckets=BUCKETS,
            registry=self.registry,
        )
        self.request_bytes = Counter(
            "ident_http_request_bytes_total",
            "Request body bytes received, by route template.",
            ("route",),
            registry=self.registry,
        )
        self.streams_open = Gauge(
            "ident_stream_sessions_open", "Websocket sessions open now.", registry=self.registry
        )
        self.streams = Counter(
            "ident_stream_sessions_opened_total",
            "Websocket sessions opened since the service started.",
            registry=self.registry,
        )

    def watch_jobs(self, counts: Callable[[], Mapping[str, int]]) -> None:
        """Report the job counts ``counts()`` at every scrape (:class:`JobCollector`)."""
        self.registry.register(JobCollector(counts))


class JobCollector:
    """``ident_jobs{state}`` and ``ident_job_queue_depth`` from ``counts()`` (jobs by state:
    the job runner's, which it refreshes from the database at every heartbeat)."""

    STATES = ("queued", "running", "done", "failed", "interrupted", "cancelled")

    def __init__(self, counts: Callable[[], Mapping[str, int]]) -> None:
        self.counts = counts

    def describe(self) -> list:
        return []  # collected at scrape time only (the runner starts with the application)

    def collect(self):
        counts = self.counts()
        jobs = GaugeMetricFamily("ident_jobs", "Estimation jobs by state.", labels=("state",))
        for state in sorted(set(self.STATES) | set(counts)):
            jobs.add_metric((state,), float(counts.get(state, 0)))
        yield jobs
        yield GaugeMetricFamily(
            "ident_job_queue_depth",
            "Estimation jobs waiting for a worker.",
            value=float(counts.get("queued", 0)),
        )


def route_template(scope: Scope) -> str:
    """The path template of the route that served ``scope`` (after routing), else
    :data:`UNMATCHED`."""
    route = scope.get("route")
    path = getattr(route, "path", None)
    return path if isinstance(path, str) else UNMATCHED


class MetricsMiddleware:
    """Count and time every HTTP request, count websocket sessions (pure ASGI)."""

    def __init__(self, app: ASGIApp, metrics: ServiceMetrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "websocket":
            self.metrics.streams.inc()
            self.metrics.streams_open.inc()
            try:
                await self.app(scope, receive, send)
            finally:
                self.metrics.streams_open.dec()
            return
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = {"code": 500}
        received = {"bytes": 0}

        async def counting_receive() -> Message:
            message = await receive()
            if message["type"] == "http.request":
                received["bytes"] += len(message.get("body", b""))
            return message

        async def status_send(message: Message) -> None:
            if message["type"] == "http.response.start":
                status["code"] = message["status"]
            await send(message)

        try:
            await self.app(scope, counting_receive, status_send)
        finally:
            route = route_template(scope)
            method = scope.get("method", "")
            self.metrics.requests.labels(method, route, str(status["code"])).inc()
            self.metrics.latency.labels(method, route).observe(time.perf_counter() - start)
            if received["bytes"]:
                self.metrics.request_bytes.labels(route).inc(received["bytes"])


router = APIRouter(tags=["health"])


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {CONTENT_TYPE_LATEST: {}}, "description": "Prometheus text."}},
    summary="Prometheus metrics: requests, latency, bytes received, streams, jobs by state",
)
def metrics(request: Request) -> Response:
    registry = request.app.state.metrics.registry
    return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)
