"""Known parameters from `identify_on_cluster`: the user's values, bit for bit, as in one
process (tests/estimation/test_estimation_known_exact.py covers every method there)."""

from __future__ import annotations

import numpy as np
import pytest

from ident.identification.distributed import identify_on_cluster
from ident.robot import planar3

KNOWN_BASE = {"beta1": 1 / 3, "beta2": 0.1, "beta6": 2.5}


@pytest.mark.parametrize(
    "config",
    [{"method": "wls"}, {"method": "constrained"}, {"method": "ols", "physical": True}],
    ids=["wls", "constrained", "physical"],
)
def test_known_base_parameters_come_back_as_given_from_the_cluster(dask_client, planar_logs,
                                                                   config):  # fmt: skip
    robot = planar3()
    est = identify_on_cluster(planar_logs[:3], robot, client=dask_client, known=KNOWN_BASE,
                              **config)  # fmt: skip
    for name, value in KNOWN_BASE.items():
        k = est.names.index(name)
        assert est.values[k] == value and est.std[k] == 0.0, (name, est.values[k], est.std[k])
        assert np.all(est.covariance[k] == 0.0) and np.all(est.covariance[:, k] == 0.0)
