# python -m blinddex.evaluate run=<run dir> [episodes=N] [seed=S]
defaults:
  - evaluate_schema
  - _self_
  - override hydra/job_logging: stdout
run: ???                 # a run directory written by blinddex.train
checkpoint: null         # default: <run>/checkpoint.pt
episodes: 4096           # independent episodes, each environment counted once
seed: 1000
max_envs: 4096           # environments per round
nthread: 0
out: null                # default: <run>/eval.json
hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
