"""Is the reported std honest on the real Panda log? The spread over disjoint time parts.

The whole log is cut into ``PARTS`` disjoint parts of equal time; each is identified on its
own with the model the cross-validation chose on the training part (every option given, so
the parts fit the same columns). If the std each part's fit reports is honest, the spread of
the parts' estimates (their standard deviation over the parts) matches it: the ratio
``spread / RMS(reported std)`` is about 1. Printed per parameter group (median over the
group) for the std ident reports (the block jackknife when the residuals are correlated) and
for the textbook std of the same fits (``select="none"``)::

    python -m tests.identification.realdata_uncertainty

The data is GPL-3.0 and stays in ``shared/`` (or ``$IDENT_SHARED``); only the ratios are kept.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass

import numpy as np

from ident._coerce import as_robot
from ident.identification import RowSpec, identify
from ident.ingest import LogMapping

PARTS = 4
"""Disjoint parts of equal time (about 5 s each of the 20 s log)."""
MODEL = {
    "filter": "butter:4:5",
    "friction": "viscous,coulomb:dahl:0.002,stribeck:0.1,offset",
    "armature": True,
}
"""What ``ident identify`` chooses on the training part with the defaults (its summary)."""
COLUMNS = "q={joint}_pos,dq={joint}_vel,tau={joint}_effort"
GROUPS = {"rigid body": ("beta",), "friction": ("fv", "fc", "fs", "fo"), "armature": ("Ia",)}


@dataclass(frozen=True)
class Honesty:
    """Per parameter group: the median over its parameters of spread / RMS reported std."""

    reported: dict[str, float]
    textbook: dict[str, float]
    methods: tuple[str, ...]


def part_fits(panda) -> Honesty:
    """The ratios of ``PARTS`` disjoint parts of the Panda log (``panda``: its folder)."""
    robot = as_robot(str(panda / "panda_arm_gaz2019_DERIVED.urdf"))
    log = LogMapping.parse(COLUMNS).read(panda / "panda_exciting_traj1_DERIVED.csv", robot=robot)
    spec = RowSpec.parse(model="torque", **MODEL)
    edges = np.searchsorted(log.t, np.linspace(log.t[0], log.t[-1], PARTS + 1))
    values, reported, textbook, methods = [], [], [], []
    for a, b in itertools.pairwise(edges):
        part = log.slice(int(a), int(b))
        est = identify([part], robot, spec=spec)
        values.append(est.values)
        reported.append(est.std)
        textbook.append(identify([part], robot, spec=spec, select="none").std)
        methods.append(est.diagnostics["uncertainty"]["method"])
    names = est.names
    spread = np.std(values, axis=0, ddof=1)

    def ratios(stds) -> dict[str, float]:
        rms = np.sqrt(np.mean(np.square(stds), axis=0))
        out = {}
        for group, prefixes in GROUPS.items():
            keep = [i for i, n in enumerate(names) if n.startswith(prefixes) and rms[i] > 0]
            out[group] = float(np.median(spread[keep] / rms[keep]))
        return out

    return Honesty(ratios(reported), ratios(textbook), tuple(methods))


def main() -> None:
    from tests.conftest import shared_path

    warnings.simplefilter("ignore")
    found = part_fits(shared_path() / "realdata" / "panda-gaz2019")
    print(f"std of the parts' fits: {', '.join(found.methods)}")
    print("| spread / RMS std (median per group) | " + " | ".join(found.reported) + " |")
    print("|---|" + "---|" * len(found.reported))
    print("| ident's std | " + " | ".join(f"{v:.2f}" for v in found.reported.values()) + " |")
    print("| textbook std | " + " | ".join(f"{v:.2f}" for v in found.textbook.values()) + " |")


if __name__ == "__main__":
    main()
