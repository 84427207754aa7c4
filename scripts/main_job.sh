#!/usr/bin/env bash
# The README's main job (about 20 min on a 2-core machine): set up, train a walking policy with the CPU
# workstation recipe (scale=workstation: fixed lr 3e-4, initial std 0.5, linear tracking weighted 2.0, pushes
# ramped in over iterations 100-300) for its first 400 iterations (2.5 M frames), evaluate it on 512 episodes
# with pushes, plot its learning curve and render it as the evaluation sees it: 4 environments under pushes for
# 10 s each, in a 2x2 grid (an episode that ends is reset and its tile says so; 480x480 px at 25 fps, x264
# crf 28: about 0.5 MB), with a strip of 6 frames spread over the 10 s.
#   scripts/main_job.sh [seed=1] [any train override]      RUNS=<dir> sets the runs root (default runs)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
RUNS=${RUNS:-runs}
SEED=0
for arg in "$@"; do
  case "$arg" in seed=*) SEED=${arg#seed=} ;; esac
done
RUN="$RUNS/locomotion/imu_pe/seed$SEED"
.venv/bin/python -m blinddex.train task=locomotion variant=imu_pe scale=workstation train.iterations=400 \
    eval.episodes=512 eval.max_envs=512 runs_root="$RUNS" "$@"
.venv/bin/python -m blinddex.plot "$RUN"
.venv/bin/python -m blinddex.render --run "$RUN" --envs 4 --seconds 10 --size 240 --fps 25 --crf 28
echo "main job done: $RUN/eval.json, $RUN/learning_curve.png, $RUN/frames.mp4"
