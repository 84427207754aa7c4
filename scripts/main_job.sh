#!/usr/bin/env bash
# The README's main job: set up, train a walking policy at CPU scale (scale=quick), evaluate it, plot it.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
RUNS=${RUNS:-runs}
.venv/bin/python -m blinddex.train task=locomotion variant=imu_pe seed=0 scale=quick runs_root="$RUNS" "$@"
.venv/bin/python -m blinddex.plot "$RUNS/locomotion/imu_pe/seed0"
