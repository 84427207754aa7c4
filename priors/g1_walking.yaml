# The walking prior that object-task runs warm-start from (init_from=prior): what produced
# g1_walking.pt. Written by python -m blinddex.priors make; replace both files together.
file: g1_walking.pt
sha256: 9cf308e4c2b3731b239c25103f9f317cc2e344b211174b5f9a74bc1b6b9aaeb0
bytes: 6108446
task: locomotion
variant: imu_pe
robot: g1
command: scripts/main_job.sh logger=none  (= python -m blinddex.train task=locomotion
  variant=imu_pe scale=workstation train.iterations=400 eval.episodes=512 eval.max_envs=512
  logger=none)
commit: 1d0dbf22f7988081220aee709cc57a6078a419a3
iteration: 400
frames: 2457600
layouts:
  actor:
    projected_gravity:
    - 0
    - 3
    ang_vel:
    - 3
    - 6
    command:
    - 6
    - 9
    q_rel:
    - 9
    - 38
    qd:
    - 38
    - 67
    last_action:
    - 67
    - 96
  critic:
    projected_gravity:
    - 0
    - 3
    ang_vel:
    - 3
    - 6
    command:
    - 6
    - 9
    q_rel:
    - 9
    - 38
    qd:
    - 38
    - 67
    last_action:
    - 67
    - 96
    base_lin_vel:
    - 96
    - 99
    base_height:
    - 99
    - 100
    feet_contact:
    - 100
    - 102
hidden:
  actor:
  - 1024
  - 512
  - 256
  critic:
  - 1024
  - 512
  - 256
evaluation:
  episodes: 4096
  seed: 1000
  iteration: 400
  metrics:
    mean_return: 29.957693099975586
    mean_episode_length: 955.64501953125
    termination_pct: 7.2509765625
    diverged_pct: 0.0
    survival_pct: 92.7490234375
    lin_vel_err: 0.4814545512199402
    estimator_err: 0.04483151063323021
    estimator_err_projected_gravity: 0.01655670255422592
    estimator_err_ang_vel: 0.19014222919940948
    estimator_err_base_lin_vel: 0.17435771226882935
  ended_by_pct:
    fall: 7.251
    body_floor_contact: 0.0
    diverged: 0.0
