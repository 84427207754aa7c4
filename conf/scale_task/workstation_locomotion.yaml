# @package _global_
# scale=workstation, task=locomotion only (composed after conf/scale/workstation.yaml; issue 16).
task:
  rewards:
    # mjlab's G1 velocity task weights linear tracking 2.0 (Isaac Lab's G1 flat task, the task file's source: 1.0).
    # imu_pe seed 0, 1701 iterations, 4096-episode evaluation with full pushes: survival 97.9 %, lin_vel_err
    # 0.208 m/s with 2.0, against 82.6 % and 0.532 m/s with 1.0, where the robot stepped in place
    # (docs/walking.md; one seed each).
    track_lin_vel_xy: {weight: 2.0}
