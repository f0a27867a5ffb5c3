#!/usr/bin/env bash
# The experiment loop on a bundled robot: design an exciting trajectory, run it in the
# simulator, identify physically consistent parameters, write them into a copy of the URDF.
#   bash docs/experiment_loop.sh [OUTDIR]      (default OUTDIR: ./experiment-loop)
# Needs `ident` on PATH, or set IDENT="python -m ident.cli".
set -euo pipefail
OUT=${1:-experiment-loop}
IDENT=${IDENT:-ident}
ROBOT=${ROBOT:-rpr}
mkdir -p "$OUT"

# 1. a 4 s rest-to-rest Fourier trajectory (3 harmonics) optimized for the wrench model
$IDENT excite --robot "$ROBOT" --model wrench --duration 4 --harmonics 3 \
    --iterations 20 --evaluations 60 --seed 0 --out "$OUT/traj.csv" --quiet

# 2. tracked in closed loop (PD+, true model) with a noisy force/torque sensor
$IDENT simulate --robot "$ROBOT" --trajectory "$OUT/traj.csv" --controller pdplus \
    --noise "wrench=0.05;seed=1" --out "$OUT/run.mcap"

# 3. physically consistent standard parameters from the logged base wrench
$IDENT identify "$OUT/run.mcap" --robot "$ROBOT" --physical --out "$OUT/estimate.json" --quiet

# 4. written into the <inertial>s of a copy of the robot's URDF
$IDENT export-urdf "$OUT/estimate.json" --robot "$ROBOT" --out "$OUT/identified.urdf"
