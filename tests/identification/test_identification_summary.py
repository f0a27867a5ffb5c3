"""Batch identification as a map-reduce: per-log summaries, a fixed merge tree, one solve."""

from __future__ import annotations

import numpy as np
import pytest

from ident.errors import InputError, NotExcitedError
from ident.estimation import ConstrainedLeastSquares, LeastSquares
from ident.identification import (
    IdentifyConfig,
    RowSpec,
    check_log,
    identify,
    iter_rows,
    make_plan,
    merge_summaries,
    pairwise_tree,
    summarize_log,
)
from ident.robot import planar3


def _rows(robot, logs, spec, problem):
    parts = [r for log in logs for r in iter_rows(robot, check_log(robot, log, spec), spec,
                                                 problem.reduce)]  # fmt: skip
    return np.concatenate([p.a for p in parts]), np.concatenate([p.y for p in parts])


def test_pairwise_tree_pairs_neighbours_level_by_level():
    assert pairwise_tree(list("abcde"), lambda x, y: f"({x}{y})") == "(((ab)(cd))e)"
    assert pairwise_tree(["a"], lambda x, y: x + y) == "a"
    with pytest.raises(InputError):
        pairwise_tree([], lambda x, y: x)


@pytest.mark.parametrize(
    "make",
    [
        lambda: LeastSquares(weighting="wls", known={2: 0.5}),
        lambda: ConstrainedLeastSquares(known={2: 0.5}, lower={0: 0.0}),
    ],
)
def test_merged_accumulations_fit_like_all_rows(make):
    rng = np.random.default_rng(3)
    a = rng.normal(size=(3000, 3, 5))
    y = a @ np.array([1.0, -2.0, 0.5, 3.0, 0.25]) + rng.normal(size=(3000, 3)) * [0.1, 0.2, 0.3]
    halves = [make().partial_fit(a[:1200], y[:1200]), make().partial_fit(a[1200:], y[1200:])]
    merged = halves[0].accumulation_.merge(halves[1].accumulation_)
    again = make().from_accumulation(merged, 3000)
    whole = make().fit(a, y)
    rel = np.abs(again.coef_ - whole.coef_) / np.abs(whole.coef_)
    assert rel.max() < 1e-14, rel  # measured: 2e-16 (LS), 6e-16 (Clarabel)
    assert again.n_samples_seen_ == 3000 and again.coef_[2] == 0.5
    with pytest.raises(InputError, match="kind"):
        LeastSquares(accumulation="normal", known={2: 0.5}).from_accumulation(merged, 3000)


def test_identify_over_logs_is_the_fit_of_all_their_rows(synth):
    robot = planar3()
    logs = [synth.make_log(robot, duration=3.0, seed=s, wrench_noise=[0.3, 0.3, 0.01])
            for s in range(5)]  # fmt: skip
    spec = RowSpec(form="accel")
    est = identify(logs, robot, method="wls", spec=spec, known={"beta2": 0.1})
    plan = make_plan(robot, IdentifyConfig(method="wls", spec=spec, known={"beta2": 0.1}))
    a, y = _rows(robot, logs, spec, plan.problem)
    whole = LeastSquares(weighting="wls", known={1: 0.1}).fit(a, y)
    rel = np.abs(est.values - whole.coef_) / np.abs(whole.coef_)
    assert rel.max() < 3e-13, rel  # measured 2.5e-14: a tree of R-factor merges vs one pass
    assert est.data["n_logs"] == 5 and est.data["n_samples_used"] == a.shape[0]
    assert est.data["duration_s"] == pytest.approx(sum(log.duration for log in logs))


def test_a_log_without_usable_rows_adds_nothing(synth):
    robot = planar3()
    long, short = synth.make_log(robot, duration=4.0), synth.make_log(robot, duration=0.05)
    plan = make_plan(robot, IdentifyConfig(method="ols"))  # filtered rows: 0.05 s is all trim
    empty = summarize_log(robot, plan, short)
    assert empty.acc is None and empty.n_rows == 0 and empty.n_samples == short.n_samples
    full = summarize_log(robot, plan, long)
    both = merge_summaries(empty, full)
    assert both.acc is full.acc and both.n_logs == 2 and both.dts == (short.dt, long.dt)
    assert np.array_equal(
        identify([short, long], robot, method="ols").values,
        identify([long], robot, method="ols").values,
    )
    with pytest.raises(NotExcitedError, match="no usable samples"):
        identify([short], robot, method="ols")
