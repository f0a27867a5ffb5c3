"""inertial_problems: the triangle-inequality test agrees with the pseudo-inertia criterion."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ident.params import from_mass_com_inertia, inertial_problems, min_pseudo_inertia_eigenvalues


def test_agrees_with_the_pseudo_inertia_criterion():
    # Wensing et al. 2017: a link is realizable iff its 4x4 pseudo-inertia is PSD; that test is
    # independent of the principal moments and the triangle inequality checked here
    rng = np.random.default_rng(0)
    agree = physical = 0
    for _ in range(2000):
        moments = rng.uniform(-0.1, 1.0, 3)
        margin = min(moments.min(), moments.sum() - 2 * moments.max())
        if abs(margin) < 1e-3:
            continue  # too close to the boundary for either test's round-off
        r = Rotation.random(random_state=rng).as_matrix()
        link = from_mass_com_inertia(
            rng.uniform(0.1, 5), rng.normal(0, 0.3, 3), r @ np.diag(moments) @ r.T
        )
        ok = not inertial_problems(link)
        assert ok == (min_pseudo_inertia_eigenvalues(link)[0] > 0), moments
        agree += 1
        physical += ok
    assert agree > 1500 and 100 < physical < agree - 100  # both outcomes well represented


def test_messages_name_the_link_and_the_fault():
    good = from_mass_com_inertia(1.0, [0, 0, 0.1], np.diag([0.1, 0.2, 0.25]))
    bad_mass = good.copy()
    bad_mass[0] = -1.0
    nan = good.copy()
    nan[6] = np.nan
    assert inertial_problems(np.concatenate([good, np.zeros(10)])) == []  # a massless link is fine
    problems = inertial_problems(np.concatenate([bad_mass, nan]), ("upper", "lower"))
    assert problems[0].startswith("upper: mass must be > 0") and "finite" in problems[1]
