"""The std ident reports on the real Panda log against the spread over disjoint time parts.

Reads ``shared/realdata/panda-gaz2019`` (skipped without it, a failure with
``IDENT_REQUIRE_SHARED=1``); the table is printed by
``python -m tests.identification.realdata_uncertainty`` (docs/realdata.md, "Uncertainty").
"""

from __future__ import annotations

import pytest
from scipy import stats

from ident.identification.uncertainty import BLOCKS, CORRELATED_RATIO
from tests.conftest import shared_dir
from tests.identification.realdata_uncertainty import part_fits


def test_the_threshold_is_the_chi2_quantile_of_independent_residuals():
    expected = stats.chi2.ppf(0.95, BLOCKS - 1) / (BLOCKS - 1)
    assert CORRELATED_RATIO == pytest.approx(expected, abs=1e-4)


@pytest.mark.slow
def test_the_reported_std_matches_the_spread_over_disjoint_parts():
    found = part_fits(shared_dir("realdata", "panda-gaz2019"))
    print("spread / RMS reported std:", found.reported, "textbook:", found.textbook)
    assert set(found.methods) == {"block jackknife"}  # the residuals are correlated
    # measured: 0.96 rigid body, 0.73 friction, 0.86 armature (textbook 1.51, 1.38, 1.44)
    for group, ratio in found.reported.items():
        assert 0.6 < ratio < 1.3, (group, ratio)
    for group, ratio in found.textbook.items():
        assert ratio > 1.25, (group, ratio)  # the textbook std is too small here
