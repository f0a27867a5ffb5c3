"""The defaults of the torque model measured on the real Panda log: the table of docs/realdata.md.

Every row is ``ident identify train.csv --robot URDF --columns ... --model torque`` with the
options of the row (none: the defaults), then ``ident predict est.json valid.csv`` with the
row's predict options (none: the defaults), scored by ``shared/realdata/tools/score_torque.py``
on the held-out last 30 % of the samples (the first 70 % train, cut by lines as written):
held-out NRMSE per joint, %. Print the table (a few minutes on one core) with::

    python -m tests.identification.realdata_defaults

The data is GPL-3.0 and stays in ``shared/`` (or ``$IDENT_SHARED``); only the scores are kept.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from typer.testing import CliRunner

from ident.cli import app

COLUMNS = "q={joint}_pos,dq={joint}_vel,tau={joint}_effort"
JOINTS = tuple(f"panda_joint{j}" for j in range(1, 8))
ANCHOR = np.array([5.99, 1.62, 2.29, 4.18, 6.25, 6.94, 19.4])
"""Held-out NRMSE (%) of plain least squares with friction and armature (shared/realdata)."""
TUNED = ["--zero-phase", "--filter", "butter:4:5", "--trim", "0.1",
         "--friction", "viscous,coulomb:dahl:0.002,offset", "--armature",
         "--resample", "median", "--max-gap", "0.01", "--method", "ols"]  # fmt: skip
"""The real-log recipe the docs gave before the defaults (issue 19), predicted with
``--filter butter:4:10``."""
TUNED_NRMSE = np.array([5.96, 1.52, 2.20, 3.31, 3.85, 5.40, 8.72])
"""Its held-out NRMSE (%), measured by this module (row "tuned recipe")."""

CANDIDATES: tuple[tuple[str, list[str], list[str]], ...] = (
    ("tuned recipe of the docs until now", TUNED, ["--filter", "butter:4:10"]),
    ("**defaults only**", [], []),
    ("`--select none` (the fixed defaults, no cross-validation)", ["--select", "none"], []),
    ("previous defaults (no friction, no armature, --resample median needed)",
     ["--friction", "none", "--no-armature", "--resample", "median", "--max-gap", "0.005"],
     ["--derivative-window", "0.05"]),
    ("`--friction viscous,coulomb,offset` (tanh, eps 0.01)",
     ["--friction", "viscous,coulomb,offset"], []),
    ("`--friction viscous,coulomb:tanh:0.05,offset`",
     ["--friction", "viscous,coulomb:tanh:0.05,offset"], []),
    ("`--friction viscous,coulomb:dahl:0.001,offset`",
     ["--friction", "viscous,coulomb:dahl:0.001,offset"], []),
    ("`--friction viscous,coulomb:dahl:0.005,offset`",
     ["--friction", "viscous,coulomb:dahl:0.005,offset"], []),
    ("`--no-armature`", ["--no-armature"], []),
    ("`--method ols`", ["--method", "ols"], []),
    ("`--zero-phase`", ["--zero-phase"], []),
    ("`--filter butter:4:10`", ["--filter", "butter:4:10"], []),
    ("`--filter butter:4:3`", ["--filter", "butter:4:3"], []),
    ("`--trim 0.1`", ["--trim", "0.1"], []),
    ("`--max-gap 0.005` (split at the dropped ticks, as before)", ["--max-gap", "0.005"], []),
    ("`--resample median`", ["--resample", "median"], []),
    ("predict `--derivative-window 0.05` (the previous default)", [],
     ["--derivative-window", "0.05"]),
    ("predict `--derivative-window 0.2`", [], ["--derivative-window", "0.2"]),
    ("predict `--filter butter:4:10`", [], ["--filter", "butter:4:10"]),
)  # fmt: skip
"""(label, extra ``ident identify`` options, ``ident predict`` options): one change at a time
from the defaults (except the first and third rows)."""


def split_lines(source: Path, folder: Path) -> tuple[Path, Path]:
    """The first ``int(0.7 N)`` sample lines and the rest, each with the header, as written."""
    lines = source.read_text().splitlines(keepends=True)
    header, samples = lines[0], lines[1:]
    cut = int(0.7 * len(samples))
    train, valid = folder / "train.csv", folder / "valid.csv"
    train.write_text(header + "".join(samples[:cut]))
    valid.write_text(header + "".join(samples[cut:]))
    return train, valid


def scorer_log(valid: Path, out: Path) -> Path:
    """The held-out part in the scorer's names (``t, q_<joint>, dq_<joint>, tau_<joint>``)."""
    names = {"t": "t"}
    for j in JOINTS:
        names |= {f"{j}_pos": f"q_{j}", f"{j}_vel": f"dq_{j}", f"{j}_effort": f"tau_{j}"}
    pd.read_csv(valid).rename(columns=names)[list(names.values())].to_csv(out, index=False)
    return out


def _run(args: list[str]) -> str:
    result = CliRunner().invoke(app, args)
    if result.exit_code != 0:
        raise RuntimeError(f"ident {' '.join(args)}: {result.output}")
    return result.output


class Held:
    """The Panda log cut into training and held-out parts in ``work``, ready to score."""

    def __init__(self, panda: Path, tools: Path, work: Path) -> None:
        self.urdf = str(panda / "panda_arm_gaz2019_DERIVED.urdf")
        self.train, self.valid = split_lines(panda / "panda_exciting_traj1_DERIVED.csv", work)
        self.measured = scorer_log(self.valid, work / "measured.csv")
        self.scorer = tools / "score_torque.py"
        self.work = work

    def nrmse(self, fit: list[str], predict: list[str], tag: str = "run") -> np.ndarray:
        """Held-out NRMSE per joint, % (identify with ``fit``, predict with ``predict``)."""
        est, pred = self.work / f"{tag}.json", self.work / f"{tag}.csv"
        _run(["identify", str(self.train), "--robot", self.urdf, "--columns", COLUMNS,
              "--model", "torque", *fit, "--out", str(est), "--quiet"])  # fmt: skip
        _run(["predict", str(est), str(self.valid), "--robot", self.urdf, "--columns", COLUMNS,
              *predict, "--out", str(pred)])  # fmt: skip
        proc = subprocess.run([sys.executable, str(self.scorer), str(self.measured), str(pred)],
                              capture_output=True, text=True, check=True)  # fmt: skip
        return np.array(json.loads(proc.stdout)["nrmse_percent"])


def _row(label: str, values: np.ndarray) -> str:
    return f"| {label} | " + " | ".join(f"{v:.3g}" for v in values) + " |"


def main() -> None:
    import warnings

    from tests.conftest import shared_path

    warnings.simplefilter("ignore")
    root = shared_path() / "realdata"
    print("| | J1 | J2 | J3 | J4 | J5 | J6 | J7 |")
    print("|---|---|---|---|---|---|---|---|")
    print(_row("plain least squares anchor", ANCHOR), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        held = Held(root / "panda-gaz2019", root / "tools", Path(tmp))
        for i, (label, fit, predict) in enumerate(CANDIDATES):
            print(_row(label, held.nrmse(fit, predict, tag=f"c{i}")), flush=True)


if __name__ == "__main__":
    main()
