"""Model selection by cross-validation over contiguous time blocks of the training logs.

The joint side of a real robot (the friction's shape, the armature) and the row filter's
corner are choices the data can make better than a fixed default: the best ones differ from
robot to robot. With ``select="cv"`` (the torque and combined models' default), the options
left at their defaults are chosen among :func:`candidates` by K-fold cross-validation in which
each fold holds out one contiguous time block of every log (never random rows: neighbouring
samples of a filtered log are not independent, and a random split would reward a model that
fits the noise).

One pass over the logs per candidate corner computes the rows of *every* friction candidate at
once (:class:`~ident.identification.jointside.ManySides`: one column per Coulomb shape), and
accumulates them per time block (:class:`~ident.estimation.accumulate.Accumulation`); each
candidate's fold fit is then a least-squares solve on a subset of the accumulated columns, with
no further pass. Every candidate is judged in the same band, the rows filtered at the highest
candidate corner (:data:`JUDGE_FACTOR` times the default's), by its held-out NRMSE per row
group (RMS error over the standard deviation of the held-out filtered measurement). The
criterion is the mean NRMSE over the groups; the default candidate is kept unless another
beats it fold by fold by more than the folds disagree (and by more than :data:`MARGIN`).

Examples
--------
>>> from ident.identification.rowspec import RowSpec
>>> pool = candidates(RowSpec.parse(model="torque"))
>>> len(pool), pool[0].label
(84, 'butter:4:5 viscous,coulomb:dahl:0.002,offset +armature')
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.errors import InputError
from ident.identification.blocks import BlockRows, block_rows, fit_grams, subset_grams
from ident.identification.jointside import JointSide, ManySides, identifiable_armature
from ident.identification.problem import Problem
from ident.identification.rowspec import RowSpec
from ident.identification.summary import pairwise_tree
from ident.identification.words import (
    DEFAULT_ARMATURE,
    DEFAULT_FILTER,
    DEFAULT_FRICTION,
    SELECT_CV,
    SELECT_NONE,
    SELECTIONS,
    TORQUE_MODELS,
)
from ident.robot import Robot

Array = NDArray[np.float64]

FOLDS = 5
"""Folds of the cross-validation: fold ``b`` holds out the ``b``-th of as many contiguous
time blocks of equal length of every log."""
CORNER_FACTORS: tuple[float, ...] = (1.0, 0.6, 2.0)
"""Candidate corners of the default Butterworth filter, as multiples of its corner (5 Hz:
5, 3 and 10 Hz); the default's first."""
JUDGE_FACTOR = max(CORNER_FACTORS)
"""The band every candidate is judged in: rows filtered at this multiple of the default
corner (10 Hz): the widest candidate band, where a model must hold for its predictions."""
COULOMB_SHAPES: tuple[tuple[str, float], ...] = (
    ("dahl", 0.002), ("dahl", 0.001), ("dahl", 0.005), ("dahl", 0.01),
    ("tanh", 0.002), ("tanh", 0.01), ("tanh", 0.05),
)  # fmt: skip
"""Candidate Coulomb shapes (Dahl's ``xc`` in rad, ``tanh``'s ``eps`` in rad/s); the
default's first."""
STRIBECK_SPEEDS: tuple[float, ...] = (0.02, 0.1)
"""Candidate Stribeck speeds, rad/s: each Coulomb shape with the offset is also tried with a
Stribeck column at each speed."""
MARGIN = 0.01
"""The default candidate is kept unless another's mean held-out NRMSE is lower by more than
this fraction of it (and by more than :data:`FLOOR`): a choice that wins by less is not worth
a less common model."""
FLOOR = 1e-6
"""NRMSE differences below this (1e-4 %) are the round-off of exact fits, not a better model."""


@dataclass(frozen=True)
class Candidate:
    """One model among which cross-validation chooses.

    Attributes
    ----------
    filter : str
        Row filter text (``butter:4:5``).
    friction : str or None
        ``--friction`` words (None: no friction).
    armature : bool
    """

    filter: str
    friction: str | None
    armature: bool

    @property
    def label(self) -> str:
        """``butter:4:5 viscous,coulomb:dahl:0.002,offset +armature``."""
        armature = " +armature" if self.armature else ""
        return f"{self.filter} {self.friction or 'no friction'}{armature}"

    def spec(self, spec: RowSpec) -> RowSpec:
        """``spec`` with this candidate's filter, friction and armature."""
        return replace(spec, filter=self.filter, friction=self.friction, armature=self.armature)

    def as_dict(self) -> dict[str, Any]:
        return {"filter": self.filter, "friction": self.friction, "armature": self.armature,
                "label": self.label}  # fmt: skip


@dataclass(frozen=True)
class Scored:
    """A candidate's held-out error.

    Attributes
    ----------
    candidate : Candidate
    nrmse : tuple of float
        Held-out NRMSE per row group (fraction, not %), in the judging band, over all folds.
    folds : tuple of float
        The criterion of each fold (mean over the groups of the fold's NRMSE; NaN for a
        fold without rows): what :func:`choose` pairs against the default's.
    n_columns : int
        The candidate's columns (parameters): the one-standard-error rule's simplicity.
    """

    candidate: Candidate
    nrmse: tuple[float, ...]
    folds: tuple[float, ...] = ()
    n_columns: int = 0

    @property
    def mean(self) -> float:
        """The criterion: the mean NRMSE over the row groups."""
        return float(np.mean(self.nrmse))


@dataclass(frozen=True)
class Selection:
    """What cross-validation chose, and why.

    Attributes
    ----------
    scored : tuple of Scored
        Every candidate, the default first.
    chosen : int
        Index of the chosen candidate in ``scored``.
    groups : tuple of str
        Names of the row groups of ``Scored.nrmse``.
    folds : int
    judged_by : str
        The filter of the judging band.
    """

    scored: tuple[Scored, ...]
    chosen: int
    groups: tuple[str, ...]
    folds: int
    judged_by: str

    @property
    def choice(self) -> Candidate:
        return self.scored[self.chosen].candidate

    def ranked(self) -> list[int]:
        """Indices of ``scored``, best first."""
        return sorted(range(len(self.scored)), key=lambda i: self.scored[i].mean)

    def record(self) -> dict[str, Any]:
        """The estimate's record (JSON): the choice, the criterion, every candidate's scores."""
        return {
            "method": SELECT_CV,
            "folds": self.folds,
            "blocks": "contiguous time blocks of every log",
            "judged_by": self.judged_by,
            "criterion": "mean held-out NRMSE over the row groups; another candidate than the "
            "default only when it beats it fold by fold by more than one standard error, "
            "then the fewest columns within one standard error of the best",
            "groups": list(self.groups),
            "chosen": self.chosen,
            "candidates": [
                {**s.candidate.as_dict(), "nrmse_percent": [round(100 * v, 4) for v in s.nrmse],
                 "mean_percent": round(100 * s.mean, 4),
                 "folds_percent": [_percent(v) for v in s.folds],
                 "n_columns": s.n_columns}
                for s in self.scored
            ],
        }  # fmt: skip


def _percent(value: float) -> float | None:
    """``value`` in %, rounded; None for NaN (a fold without rows), so the record is JSON."""
    return round(100 * value, 4) if np.isfinite(value) else None


def selects(select: str, spec: RowSpec) -> bool:
    """Whether ``select`` asks for the cross-validation pass for ``spec``: ``cv`` and the
    torque or combined model. With every option given there is one candidate and nothing to
    choose, and the run still gets the block jackknife of its uncertainty
    (:mod:`~ident.identification.uncertainty`).

    Raises
    ------
    InputError
        On an unknown ``select`` word.
    """
    if select not in SELECTIONS:
        raise InputError(f"select must be one of {', '.join(SELECTIONS)}, got {select!r}")
    return select == SELECT_CV and spec.model in TORQUE_MODELS


def weighted(plan: Any) -> bool:
    """Whether the fit of ``plan`` (a :class:`~ident.identification.plan.Plan`) weighs its row
    groups as ``wls`` does (its estimator's ``weighting``; the recursive ones have none): the
    cross-validation's fold fits and the jackknife's do the same."""
    estimator = plan.method.build(plan.problem, plan.options, None)
    return estimator.get_params().get("weighting") == "wls"


def candidates(spec: RowSpec) -> tuple[Candidate, ...]:
    """The candidates for ``spec``: every option left at its default varies, the others stay.

    The torque and combined models only (the base wrench sees no joint side), and only the
    options that were not given (``spec.defaulted``, from
    :meth:`~ident.identification.RowSpec.parse`): the filter's corner when the filter is the
    default (:data:`CORNER_FACTORS`, filtered forms); the friction when it is
    :data:`~ident.identification.words.DEFAULT_FRICTION` (the Coulomb shapes of
    :data:`COULOMB_SHAPES` with the offset, without it, and with a Stribeck term at each of
    :data:`STRIBECK_SPEEDS`); the armature. The first candidate is ``spec``'s own.
    """
    own = Candidate(spec.filter, spec.friction, spec.armature)
    if spec.model not in TORQUE_MODELS:
        return (own,)
    free = spec.defaulted
    filters = [spec.filter]
    if "filter" in free and spec.filtered and spec.filter == DEFAULT_FILTER:
        order, corner = spec.spec.order, spec.spec.corner_hz()
        filters = [f"butter:{order}:{factor * corner:g}" for factor in CORNER_FACTORS]
    frictions = [spec.friction]
    if "friction" in free and spec.friction == DEFAULT_FRICTION:
        frictions = []
        for low in ((), *((f"stribeck:{v:g}",) for v in STRIBECK_SPEEDS), None):
            for shape, width in COULOMB_SHAPES:
                words = ["viscous", f"coulomb:{shape}:{width:g}", *(low or ()), "offset"]
                frictions.append(",".join(words if low is not None else words[:-1]))
    armatures = [spec.armature]
    if "armature" in free and spec.armature == DEFAULT_ARMATURE:
        armatures = [DEFAULT_ARMATURE, not DEFAULT_ARMATURE]
    return tuple(Candidate(f, fr, a) for f in filters for fr in frictions for a in armatures)


def judging_filter(spec: RowSpec, pool: Sequence[Candidate]) -> str:
    """The filter of the judging band: the candidates' widest (:data:`JUDGE_FACTOR`)."""
    filters = {c.filter for c in pool}
    if len(filters) == 1:
        return next(iter(filters))
    return f"butter:{spec.spec.order}:{JUDGE_FACTOR * spec.spec.corner_hz():g}"


@dataclass(frozen=True)
class SelectionRows:
    """What the cross-validation needs of the logs: the :class:`BlockRows` of every filter.

    A few ``K g (c + 1)^2`` floats per filter whatever the logs' length: one log's is made
    where the log is read (:func:`selection_rows`, a cluster's worker), and they merge
    (:meth:`merged`) like the fit's accumulations.
    """

    by_filter: dict[str, BlockRows]

    def merged(self, other: SelectionRows) -> SelectionRows:
        return SelectionRows({k: v.merged(other.by_filter[k]) for k, v in self.by_filter.items()})


def select(
    logs: Sequence[Any],
    robots: Sequence[Robot],
    problem: Problem,
    spec: RowSpec,
    *,
    weighted: bool,
    progress: Callable[[int, int], None] | None = None,
) -> Selection | None:
    """Cross-validate the :func:`candidates` of ``spec`` on ``logs``.

    Parameters
    ----------
    logs : sequence of Log
        In the robot's order (:func:`~ident.identification.rows.check_log`).
    robots : sequence of Robot
        The robot of each log (its gravity).
    problem : Problem
        The parameterization (base columns, known values) of ``spec``.
    spec : RowSpec
    weighted : bool
        Fit as the two-step weighted least squares (``wls``) does, else ordinary.
    progress : callable, optional
        ``progress(passes_done, passes_total)``: one pass per log and candidate filter.
    """
    per_log = len(selection_filters(spec))
    parts = []
    for i, (log, robot) in enumerate(zip(logs, robots, strict=True)):
        parts.append(
            selection_rows(
                robot, log, problem, spec, _offset(progress, i * per_log, len(logs) * per_log)
            )
        )
    return choose(pairwise_tree(parts, SelectionRows.merged), problem, spec, weighted=weighted)


def _offset(
    progress: Callable[[int, int], None] | None, before: int, total: int
) -> Callable[[int, int], None] | None:
    """One log's ``progress(done, passes)`` as the run's (``before`` passes done already)."""
    if progress is None:
        return None
    return lambda done, _passes: progress(before + done, total)


def selection_filters(spec: RowSpec) -> list[str]:
    """The filters whose rows the cross-validation needs: the candidates' and the judge's."""
    pool = candidates(spec)
    return list(dict.fromkeys([c.filter for c in pool] + [judging_filter(spec, pool)]))


def selection_rows(
    robot: Robot,
    log: Any,
    problem: Problem,
    spec: RowSpec,
    progress: Callable[[int, int], None] | None = None,
) -> SelectionRows:
    """One log's rows for the cross-validation: one pass per :func:`selection_filters`.

    The log is cut into :data:`FOLDS` blocks of equal time; a row belongs to the block of
    its time stamp. ``robot`` is the log's (its gravity); ``progress(done, passes)``.
    """
    many = _many(candidates(spec))
    filters = selection_filters(spec)
    out = {}
    for i, text in enumerate(filters):
        out[text] = block_rows(robot, log, problem, replace(spec, filter=text), FOLDS, many)
        if progress is not None:
            progress(i + 1, len(filters))
    return SelectionRows(out)


def choose(
    rows: SelectionRows, problem: Problem, spec: RowSpec, *, weighted: bool
) -> Selection | None:
    """Score every candidate of ``spec`` on the logs' ``rows`` and choose.

    The default is kept unless another candidate beats it significantly (:func:`_choice`).
    None when fewer than two blocks hold rows (nothing to hold out: the fit
    then runs with the options as they are, and says why it has no rows if it has none).
    """
    pool = candidates(spec)
    judged_by = judging_filter(spec, pool)
    if np.count_nonzero(rows.by_filter[judged_by].n.sum(axis=1)) < 2:
        return None
    robot = problem.robot
    many, keep = _many(pool), identifiable_armature(robot)
    n_fixed = problem.base.n_base + problem.n_bias
    grams = {f: b.grams() for f, b in rows.by_filter.items()}
    scored = []
    for candidate in pool:
        side = JointSide.parse(candidate.friction, candidate.armature)
        joint = [] if side.empty else [n_fixed + i for i in many.indices(robot, side, keep)]
        columns = np.array(list(range(n_fixed)) + joint, dtype=np.intp)
        fit = rows.by_filter[candidate.filter]
        nrmse, folds = _held_out(fit, grams[candidate.filter], rows.by_filter[judged_by],
                                 grams[judged_by], columns, problem.known_base,
                                 weighted)  # fmt: skip
        scored.append(Scored(candidate, tuple(map(float, nrmse)), tuple(map(float, folds)),
                             len(columns)))  # fmt: skip
    chosen = _choice(scored)
    return Selection(tuple(scored), chosen, tuple(spec.group_names(robot)), FOLDS, judged_by)


def _choice(scored: Sequence[Scored]) -> int:
    """The index of the chosen candidate (the default is index 0).

    1. The candidates that **beat the default**: their fold-by-fold improvement ``d_b``
       (the default's criterion minus theirs, fold ``b``) has a mean above its standard error
       ``std(d) / sqrt(folds)``, above :data:`MARGIN` of the default's criterion and above
       :data:`FLOOR`. None: the default (a win smaller than the folds' disagreement is noise).
    2. Among those, the best (lowest mean NRMSE), and every one **not worse than the best**
       by more than the standard error of their fold-by-fold difference.
    3. Of these, the one with the fewest columns (then the lower mean): the one-standard-error
       rule, a simpler model where the data cannot tell the difference.
    """
    beats = [i for i in range(1, len(scored)) if _better(scored[0], scored[i], margin=True)]
    if not beats:
        return 0
    best = min(beats, key=lambda i: scored[i].mean)
    near = [i for i in beats if i == best or not _better(scored[i], scored[best])]
    return min(near, key=lambda i: (scored[i].n_columns, scored[i].mean))


def _better(than: Scored, candidate: Scored, *, margin: bool = False) -> bool:
    """Whether ``candidate`` beats ``than`` fold by fold by more than the standard error of
    the difference (and, with ``margin``, by more than :data:`MARGIN` and :data:`FLOOR`)."""
    d = np.asarray(than.folds) - np.asarray(candidate.folds)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return False
    gain, error = float(d.mean()), float(d.std(ddof=1) / np.sqrt(d.size))
    if margin:
        return gain > max(error, MARGIN * than.mean, FLOOR)
    return gain > error


def with_selection(estimate: Any, selection: Selection | None) -> Any:
    """The :class:`~ident.estimation.estimate.Estimate` with the cross-validation's record
    (``diagnostics["selection"]``; unchanged without a selection)."""
    if selection is None:
        return estimate
    return replace(estimate, diagnostics={**estimate.diagnostics, "selection": selection.record()})


def _many(pool: Sequence[Candidate]) -> ManySides:
    """The joint-side columns of every candidate of ``pool`` at once."""
    shapes, speeds = [], []
    for c in pool:
        side = JointSide.parse(c.friction, c.armature)
        if "coulomb" in side.terms:
            shapes.append((side.coulomb_shape, side.width))
        if "stribeck" in side.terms:
            speeds.append(side.stribeck_speed)
    return ManySides(tuple(dict.fromkeys(shapes)), tuple(dict.fromkeys(speeds)))


def _held_out(
    fit: BlockRows,
    fit_gram: Array,
    judge: BlockRows,
    judge_gram: Array,
    columns: Array,
    known_base: dict[int, float],
    weighted: bool,
) -> Array:
    """Held-out NRMSE of the fold fits on ``columns`` of ``fit``, judged on ``judge``: per
    group over all folds (g,), and the mean over the groups per fold (K,).

    ``fit_gram``, ``judge_gram`` (B, g, p+1, p+1): the Gram matrices of their blocks. Known base
    parameters (``known_base``, indices among ``columns``) are moved to the target.
    """
    transform, train = subset_grams(fit_gram, columns, known_base)  # fold k holds block k out
    x = fit_grams(train.sum(axis=0) - train, fit.n.sum(axis=0) - fit.n, weighted)  # (K, s)
    v = np.concatenate([x, -np.ones((FOLDS, 1))], axis=1) @ transform.T  # (K, p+1)
    held_n = judge.n
    sse = np.maximum(np.einsum("ki,kgij,kj->kg", v, judge_gram, v), 0.0)
    sse[~held_n.any(axis=1)] = 0.0
    n = judge.n.sum(axis=0)
    mean = judge.total.sum(axis=0) / np.maximum(n, 1.0)
    std = np.sqrt(np.maximum(judge.squares.sum(axis=0) / np.maximum(n, 1.0) - mean**2, 1e-300))
    pooled = np.sqrt(sse.sum(axis=0) / np.maximum(n, 1.0)) / std
    with np.errstate(invalid="ignore", divide="ignore"):
        per_fold = np.sqrt(sse / held_n) / std  # NaN where a fold has no rows
    return pooled, per_fold.mean(axis=1)


__all__ = [
    "CORNER_FACTORS",
    "COULOMB_SHAPES",
    "FOLDS",
    "MARGIN",
    "SELECT_NONE",
    "Candidate",
    "Scored",
    "Selection",
    "SelectionRows",
    "candidates",
    "choose",
    "select",
    "selection_filters",
    "selection_rows",
    "selects",
    "weighted",
    "with_selection",
]
