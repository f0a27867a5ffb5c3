"""docs/experiment_loop.sh runs end to end: excite -> simulate -> identify -> export-urdf."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from ident.baseparams import base_parameters
from ident.robot import load_robot

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "docs" / "experiment_loop.sh"


def test_experiment_loop_script(tmp_path):
    assert os.access(SCRIPT, os.X_OK)
    env = dict(os.environ)
    env["IDENT"] = f"{sys.executable} -m ident.cli"
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    out = tmp_path / "loop"
    run = subprocess.run(
        ["bash", str(SCRIPT), str(out)], env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr  # its duration is timed by benchmarks/, not here

    urdf = out / "identified.urdf"
    model = pin.buildModelFromUrdf(str(urdf))
    original = load_robot("rpr")
    assert model.nq == original.n_joints
    assert all(inertia.mass > 0 for inertia in list(model.inertias)[1:])
    # the exported inertials carry the estimate: its base parameters, recomputed from the file
    estimate = json.loads((out / "estimate.json").read_text())
    values = np.asarray(estimate["values"])
    exported = base_parameters(original).values(load_robot(str(urdf)).nominal)
    np.testing.assert_allclose(exported, values, rtol=1e-9, atol=1e-9 * np.abs(values).max())
