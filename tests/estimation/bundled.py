"""The bundled logs identified by the CLI: the cases of ``tests/data/estimates``.

``tests/data/estimates/bundled_estimates.json`` holds the values and standard deviations
``ident identify`` wrote for each case below before the speed work of issue 24 (numpy's QR
and triangular solves instead of scipy's, block updates of the recursive estimators);
``tests/estimation/test_estimation_movement.py`` runs the cases again and states how far the
numbers moved. Regenerate (only on purpose: it resets "before") with
``.venv/bin/python -m tests.estimation.bundled --write``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LOGS = REPO / "datasets" / "logs"
STORE = REPO / "tests" / "data" / "estimates" / "bundled_estimates.json"

_P3_MCAP = ("planar3_excitation.mcap",)
_P3_CSV = ("planar3_excitation.csv",)
_PANDA = ("panda_excitation.mcap",)
_RLS = ("--method", "rls")
_KALMAN = ("--method", "kalman")

#: name -> (logs, robot, extra CLI arguments)
CASES: dict[str, tuple[tuple[str, ...], str, tuple[str, ...]]] = {
    "planar3-mcap-wls": (_P3_MCAP, "planar3", ()),
    "planar3-mcap-ols": (_P3_MCAP, "planar3", ("--method", "ols")),
    "planar3-mcap-rls": (_P3_MCAP, "planar3", ("--method", "rls")),
    "planar3-mcap-rls-forgetting": (_P3_MCAP, "planar3", (*_RLS, "--forgetting", "0.9999")),
    "planar3-mcap-kalman": (_P3_MCAP, "planar3", ("--method", "kalman")),
    "planar3-mcap-kalman-q": (_P3_MCAP, "planar3", (*_KALMAN, "--process-noise", "1e-12")),
    "planar3-mcap-gradient": (_P3_MCAP, "planar3", ("--method", "gradient")),
    "planar3-mcap-torque": (_P3_MCAP, "planar3", ("--model", "torque")),
    "planar3-mcap-combined": (_P3_MCAP, "planar3", ("--model", "combined")),
    "planar3-mcap-physical": (_P3_MCAP, "planar3", ("--physical",)),
    "planar3-csv-wls": (_P3_CSV, "planar3", ()),
    "planar3-csv-ols": (_P3_CSV, "planar3", ("--method", "ols")),
    "planar3-csv-rls": (_P3_CSV, "planar3", ("--method", "rls")),
    "planar3-csv-kalman": (_P3_CSV, "planar3", ("--method", "kalman")),
    "planar3-csv-accel": (_P3_CSV, "planar3", ("--filter", "accel")),
    "planar3-csv-torque": (_P3_CSV, "planar3", ("--model", "torque")),
    "panda-mcap-wls": (_PANDA, "panda", ()),
    "panda-mcap-ols": (_PANDA, "panda", ("--method", "ols")),
    "panda-mcap-rls": (_PANDA, "panda", ("--method", "rls")),
    "panda-mcap-kalman": (_PANDA, "panda", ("--method", "kalman")),
    "panda-mcap-kalman-q": (_PANDA, "panda", (*_KALMAN, "--process-noise", "1e-12")),
}  # fmt: skip


#: the options every case states, so that a change of a default does not move "before"
PINNED = {"--method": "wls", "--filter": "butter:4:5", "--model": "wrench", "--select": "none"}


def args_of(name: str, out: Path) -> list[str]:
    """The ``ident`` arguments of one case, writing its estimate to ``out``."""
    logs, robot, extra = CASES[name]
    pinned = [x for key, value in PINNED.items() if key not in extra for x in (key, value)]
    if "--model" in extra:  # joint-side rows: friction and armature stated (defaults move)
        pinned += ["--friction", "viscous", "--armature"]
    return ["identify", *(str(LOGS / log) for log in logs), "--robot", robot, *extra,
            *pinned, "--out", str(out), "--quiet"]  # fmt: skip


def run_case(name: str, folder: Path) -> dict:
    """Run one case in a fresh ``python -m ident.cli`` and return its estimate JSON."""
    out = folder / f"{name}.json"
    proc = subprocess.run([sys.executable, "-m", "ident.cli", *args_of(name, out)],
                          capture_output=True, text=True, cwd=REPO, timeout=600)  # fmt: skip
    if proc.returncode != 0:
        raise RuntimeError(f"{name}: {proc.stderr[-2000:]}")
    return json.loads(out.read_text())


def summary(estimate: dict) -> dict:
    """What the store keeps of an estimate: names, values, std, the method and its residuals."""
    diag = estimate.get("diagnostics") or {}
    return {
        "method": estimate["method"],
        "names": estimate["names"],
        "values": estimate["values"],
        "std": estimate["std"],
        "residual_rms": diag.get("residual_rms"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write {STORE.relative_to(REPO)}")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cases = {name: summary(run_case(name, Path(tmp))) for name in CASES}
    text = json.dumps({"cases": cases}, indent=1) + "\n"
    if args.write:
        STORE.parent.mkdir(parents=True, exist_ok=True)
        STORE.write_text(text)
    else:
        print(text)


if __name__ == "__main__":
    main()
