"""Identification: the use case ``logs + robot + user options -> rows -> estimator -> Estimate``.

The CLI, the service's job worker and its websocket call this layer and nothing below it for
identification; every user-facing option of the rows is parsed here once.

- :mod:`.words` -- the row forms, the accelerations words, the defaults;
- :mod:`.options` -- :data:`OPTIONS`, the one table of options (names, types, defaults, help)
  the CLI, the HTTP API, the websocket and the Python keywords are made from or checked
  against;
- :mod:`.rowspec` -- :class:`RowSpec`, parsed once from those words;
- :mod:`.rows` -- regressor rows from a log, chunk by chunk (:func:`iter_rows`,
  :class:`RowStream`);
- :mod:`.problem` -- base parameters, known values (:func:`make_problem`);
- :mod:`.basecache` -- base parameters kept in the user's cache between processes;
- :mod:`.methods` -- the table of estimation methods (:data:`METHODS`);
- :mod:`.plan` -- :class:`Plan`, what a run settles from the choices alone (:func:`make_plan`);
- :mod:`.fitting` -- an estimator fed rows, with the side accumulation of recursive methods;
- :mod:`.summary` -- a log's accumulated rows (:class:`LogSummary`) and the merge tree;
- :mod:`.batch` -- :func:`identify` (summaries, merge, solve; recursive methods in order);
- :mod:`.validation` -- :func:`predict`, :func:`validate` (a held-out log);
- :mod:`.prediction` -- :func:`predict_measurements`, what a log measured by the model at its
  stamps (``ident predict``);
- :mod:`.streaming` -- :class:`StreamIdentifier`, what the websocket wraps;
- :mod:`.distributed` -- :func:`identify_on_cluster`, :func:`validate_on_cluster`: the batch
  methods on a Dask cluster (``distributed`` imported on first use).

The names are imported on first use (:pep:`562`), so ``from ident.identification import
DEFAULT_FILTER`` does not load the estimators (cvxpy) for a CLI's ``--help``.

Examples
--------
>>> from ident.identification import RowSpec, identify          # doctest: +SKIP
>>> est = identify([log], planar3(), method="wls", spec=RowSpec.parse("first:30"))  # doctest: +SKIP
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

_HOME: dict[str, str] = {
    "ACCEL_WORDS": "words",
    "DEFAULT_FILTER": "words",
    "Estimate": "batch",
    "FORMS": "words",
    "IdentifyConfig": "plan",
    "LogSummary": "summary",
    "METHODS": "methods",
    "Method": "methods",
    "OPTION": "options",
    "OPTIONS": "options",
    "Option": "options",
    "PredictedMeasurements": "prediction",
    "Plan": "plan",
    "Prediction": "validation",
    "PredictionError": "streaming",
    "Problem": "problem",
    "RowSpec": "rowspec",
    "RowStream": "rows",
    "Rows": "rows",
    "StreamIdentifier": "streaming",
    "StreamReport": "streaming",
    "Validated": "validation",
    "Validation": "validation",
    "assess": "validation",
    "check_log": "rows",
    "identify": "batch",
    "identify_on_cluster": "distributed",
    "iter_rows": "rows",
    "make_plan": "plan",
    "make_problem": "problem",
    "merge_summaries": "summary",
    "method_named": "methods",
    "pairwise_tree": "summary",
    "predict": "validation",
    "predict_measurements": "prediction",
    "solve_summary": "batch",
    "split_known": "problem",
    "summarize_log": "summary",
    "validate": "validation",
    "validate_on_cluster": "distributed",
    "validation_summary": "validation",
    "with_validation": "validation",
}
__all__ = [
    "ACCEL_WORDS",
    "DEFAULT_FILTER",
    "FORMS",
    "METHODS",
    "OPTION",
    "OPTIONS",
    "Estimate",
    "IdentifyConfig",
    "LogSummary",
    "Method",
    "Option",
    "Plan",
    "PredictedMeasurements",
    "Prediction",
    "PredictionError",
    "Problem",
    "RowSpec",
    "RowStream",
    "Rows",
    "StreamIdentifier",
    "StreamReport",
    "Validated",
    "Validation",
    "assess",
    "check_log",
    "identify",
    "identify_on_cluster",
    "iter_rows",
    "make_plan",
    "make_problem",
    "merge_summaries",
    "method_named",
    "pairwise_tree",
    "predict",
    "predict_measurements",
    "solve_summary",
    "split_known",
    "summarize_log",
    "validate",
    "validate_on_cluster",
    "validation_summary",
    "with_validation",
]

if TYPE_CHECKING:
    from ident.identification.batch import Estimate, identify, solve_summary
    from ident.identification.distributed import identify_on_cluster, validate_on_cluster
    from ident.identification.methods import METHODS, Method, method_named
    from ident.identification.options import OPTION, OPTIONS, Option
    from ident.identification.plan import IdentifyConfig, Plan, make_plan
    from ident.identification.prediction import PredictedMeasurements, predict_measurements
    from ident.identification.problem import Problem, make_problem, split_known
    from ident.identification.rows import Rows, RowStream, check_log, iter_rows
    from ident.identification.rowspec import RowSpec
    from ident.identification.streaming import PredictionError, StreamIdentifier, StreamReport
    from ident.identification.summary import (
        LogSummary,
        merge_summaries,
        pairwise_tree,
        summarize_log,
    )
    from ident.identification.validation import (
        Prediction,
        Validated,
        Validation,
        assess,
        predict,
        validate,
        validation_summary,
        with_validation,
    )
    from ident.identification.words import ACCEL_WORDS, DEFAULT_FILTER, FORMS


def __getattr__(name: str) -> Any:
    try:
        module = _HOME[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
