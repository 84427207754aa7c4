# Results known only from the docs pages: their run directories were not kept. `python -m blinddex.tables
# docs/results` prints each row marked "documented only" until a run directory of the same task, variant and
# seed (docs/results/<task>/<variant>/seed<k>/ with config.yaml, git.txt, eval.json) replaces it.
# frames: training frames; hours: summed collection + update time; date and commit: where the result was
# documented (the code's commit, where the page names another, in `note`); cpu: the machine that trained it.
rows:
  - {task: locomotion, variant: imu_pe, seed: 0,
     metrics: {survival_pct: 97.9, lin_vel_err: 0.208, estimator_err: 0.035},
     frames: 10450944, hours: 1.32, date: 2026-12-15, commit: 622b355,
     cpu: "Intel Xeon with AMX (amx_bf16), 2 cores", page: docs/walking.md,
     note: "scale=workstation (linear tracking 2.0), 1701 iterations, 4096-episode evaluation with full pushes"}
  - {task: locomotion, variant: noimu_pe, seed: 0,
     metrics: {survival_pct: 93.2, lin_vel_err: 0.262, estimator_err: 0.062},
     frames: 10450944, hours: 1.30, date: 2026-12-15, commit: 05b81ba,
     cpu: "Intel Xeon with AMX (amx_bf16), 2 cores", page: docs/walking.md,
     note: "scale=workstation (linear tracking 2.0), 1701 iterations, 4096-episode evaluation with full pushes"}
  - {task: locomotion, variant: noimu_nope, seed: 0,
     metrics: {survival_pct: 95.3, lin_vel_err: 0.267, estimator_err: 0.075},
     frames: 10450944, hours: 1.02, date: 2026-12-15, commit: cb52c49,
     cpu: "Intel Xeon with AMX (amx_bf16), 2 cores", page: docs/walking.md,
     note: "scale=workstation (linear tracking 2.0), 1701 iterations, from a frozen copy of 05b81ba"}
  - {task: football, variant: privileged, seed: 0,
     metrics: {success_pct: 0.0, loc_err_cm: 0.11},
     frames: 3686400, hours: 1.45, date: 2026-12-18, commit: 977e7b3,
     cpu: "Intel Xeon Skylake 2.0 GHz, 2 cores, no bf16 units", page: docs/football.md,
     note: "scale=workstation, 600 iterations, from a frozen copy of d9fd129, 1024-episode evaluation"}
  - {task: skateboard, variant: privileged, seed: 0,
     metrics: {success_pct: 0.0, pose_err: 0.0088},
     frames: 3618816, hours: 1.0, date: 2026-12-15, commit: 8981be7,
     cpu: "Intel Xeon with AMX (amx_bf16), 2 cores", page: docs/skateboard.md,
     note: "scale=workstation as it then was (fixed lr), 589 iterations, code 0c70b9a, 1024-episode evaluation"}
  - {task: suitcase, variant: privileged, seed: 0,
     metrics: {success_pct: 0.0, tipping_pct: 0.0, se_err: 0.0066},
     frames: 6082560, hours: 1.0, date: 2026-12-15, commit: 25c8877,
     cpu: "Intel Xeon with AMX (amx_bf16), 2 cores", page: docs/suitcase.md,
     note: "scale=workstation as it then was (fixed lr), 990 iterations, code f85163f, 1024-episode evaluation"}
