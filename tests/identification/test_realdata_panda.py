"""The real Franka Panda log of Gaz et al. (RA-L 2019): torque model without accelerations.

Train on the first 70 % of the samples (index split, as the published least-squares anchor),
predict the last 30 %, score with ``shared/realdata/tools/score_torque.py`` (run as is).
The data is GPL-3.0 and stays in shared/; nothing is copied into the repository.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from ident.identification import RowSpec, identify, predict
from ident.ingest import Log
from ident.robot import load_robot
from tests.conftest import shared_dir

ANCHOR = np.array([5.99, 1.62, 2.29, 4.18, 6.25, 6.94, 19.4])
"""Held-out NRMSE (%) of plain least squares with friction and armature (issue 10)."""
FRICTION = "viscous,coulomb:dahl:0.002,offset"
ARMATURE = False
"""No rotor-inertia columns: Franka's torque sensors sit on the link side of the gears (with
them least squares wants negative ``Ia`` on joints 3-7 and J1 ends at 6.01 %, above 5.99)."""
JOINTS = tuple(f"panda_joint{j}" for j in range(1, 8))


def _convention(frame: pd.DataFrame) -> pd.DataFrame:
    """Upstream names (``panda_joint1_pos``) to ident's CSV names (``q_panda_joint1``)."""
    names = {"t": "t"}
    for j in JOINTS:
        names |= {f"{j}_pos": f"q_{j}", f"{j}_vel": f"dq_{j}", f"{j}_effort": f"tau_{j}"}
    return frame.rename(columns=names)[list(names.values())]


def _uniform_log(frame: pd.DataFrame) -> Log:
    """The joint log on a uniform grid at the median step, by linear interpolation."""
    t = frame["t"].to_numpy()
    grid = np.arange(t[0], t[-1], float(np.median(np.diff(t))))

    def cols(prefix):
        return np.column_stack([np.interp(grid, t, frame[f"{prefix}_{j}"]) for j in JOINTS])

    return Log(t=grid, q=cols("q"), dq=cols("dq"), tau=cols("tau"),
               wrench=np.zeros((grid.size, 6)), joint_names=JOINTS)  # fmt: skip


@pytest.mark.slow
def test_panda_held_out_torques_beat_the_least_squares_anchor(tmp_path):
    folder = shared_dir("realdata", "panda-gaz2019")
    frame = _convention(pd.read_csv(folder / "panda_exciting_traj1_DERIVED.csv"))
    cut = int(0.7 * len(frame))
    train, valid = frame.iloc[:cut], frame.iloc[cut:].reset_index(drop=True)
    robot = load_robot(str(folder / "panda_arm_gaz2019_DERIVED.urdf"))
    fit_spec = RowSpec(form="zero-phase", filter="butter:4:5", model="torque",
                       friction=FRICTION, armature=ARMATURE, trim=0.1)  # fmt: skip
    est = identify([_uniform_log(train)], robot, method="ols", spec=fit_spec)
    score_spec = RowSpec(form="zero-phase", filter="butter:4:10", model="torque",
                         friction=FRICTION, armature=ARMATURE, trim=0.0)  # fmt: skip
    pred = predict(est, robot, _uniform_log(valid), score_spec)
    out = pd.DataFrame(pred.predicted, columns=[f"tau_{j}" for j in JOINTS])
    out.insert(0, "t", pred.t)
    out.to_csv(tmp_path / "pred.csv", index=False)
    valid.to_csv(tmp_path / "valid.csv", index=False)
    scorer = shared_dir("realdata", "tools", "score_torque.py")
    args = [sys.executable, str(scorer), str(tmp_path / "valid.csv"), str(tmp_path / "pred.csv")]
    proc = subprocess.run(args, capture_output=True, text=True, check=True)
    nrmse = np.array(json.loads(proc.stdout)["nrmse_percent"])
    print("ident held-out NRMSE %:", nrmse)
    assert np.all(nrmse <= ANCHOR), (nrmse, ANCHOR)
