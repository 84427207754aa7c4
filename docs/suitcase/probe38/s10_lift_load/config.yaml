seed: 0
runs_root: runs
run_dir: ~/blinddex-runs/suitcase/privileged/s10_seed0
force: false
teacher: null
init_from: null
init_from_parts:
- actor
- critic
fork_from: ~/blinddex-runs/snap/s8_it500
device: auto
env:
  num_envs: 256
  nthread: 0
  backend: batch
  warp:
    device: cpu
    nconmax: 64
    njmax: 320
train:
  iterations: 700
  checkpoint_every: 50
  torch_threads: 0
  max_diverged_frac: 0.05
  precision: auto
  video_every: 0
  video_seconds: 4.0
  precision_resolved: fp32
curriculum:
  push_ramp_iterations:
  - 100
  - 300
  spawn_ramp_iterations:
  - 100
  - 300
  soft_terminations:
    illegal_case_contact:
      penalty: -0.005
      until_iteration: 300
  start_on_object: null
  object_damping: null
  balance_assist:
    tilt_stiffness: 300.0
    height_stiffness: 3000.0
    ramp_iterations:
    - 250
    - 500
estimator:
  hidden:
  - 256
  - 256
  - 256
  - 128
  input_eps: 0.01
  target_eps: 0.0001
eval:
  enabled: true
  episodes: 512
  seed: 1000
  max_envs: 512
task:
  name: suitcase
  episode_s: 8.0
  train_episode_s: null
  iterations: 6000
  soft_joint_limit: 0.9
  init:
    joint_pos_noise: 0.05
    base_vel_noise: 0.05
  noise:
    projected_gravity: 0.05
    ang_vel: 0.2
    q_rel: 0.01
    qd: 1.5
  domain_randomization:
    mass_scale:
    - 0.9
    - 1.1
    friction:
    - 0.4
    - 1.2
    motor_strength:
    - 0.9
    - 1.1
  rewards:
    hand_to_handle:
      weight: 2.0
      std: 0.3
    hand_in_gap:
      weight: 4.0
      std: 0.04
    hand_alignment:
      weight: 2.0
      std: 0.1
    handle_contact:
      weight: 4.0
    lift:
      weight: 10.0
      target_m: 0.1
    lift_load:
      weight: 10.0
    case_upright:
      weight: -10.0
    joint_pose: null
    alive:
      weight: 1.0
    lin_vel_z:
      weight: -0.5
    ang_vel_xy:
      weight: -0.05
    flat_orientation:
      weight: -2.0
    joint_torques:
      weight: -1.5e-07
    joint_acc:
      weight: -2.5e-07
    action_rate:
      weight: -0.01
    joint_pos_limits:
      weight: -1.0
    upper_body_deviation:
      weight: 0.0
    termination:
      weight: -200.0
  terminations:
    fall:
      max_tilt_deg: 45.0
      min_base_height: 0.5
    feet_off_ground:
      max_s: 0.1
    foot_slide:
      max_speed: 1.0
    joint_velocity:
      max_qd: 25.0
      per_joint:
        .*_wrist_.*: 45.0
        .*_(shoulder_.*|elbow)_joint: 45.0
        .*_hip_yaw_joint: 40.0
    suitcase_tilt: {}
    suitcase_drop: {}
    illegal_table_contact: {}
    illegal_case_contact: {}
    illegal_ground_contact: {}
  soft_terminations:
    illegal_case_contact:
      penalty: -0.005
      until_iteration: 300
  events: {}
  balance_assist:
    tilt_stiffness: 300.0
    height_stiffness: 3000.0
    ramp_iterations:
    - 250
    - 500
  success_lift_m: 0.03
  success_hold_s: 0.5
  tip_deg: 30.0
  torso_body: torso_link
  case:
    length:
    - 0.38
    - 0.45
    height:
    - 0.3
    - 0.35
    thickness:
    - 0.1
    - 0.13
    mass:
    - 2.0
    - 4.0
    recess_depth: 0.04
    recess_span: 0.11
    bar_radius: 0.011
    friction: 0.5
    spawn:
      x:
      - 0.48
      - 0.68
      y:
      - -0.15
      - 0.05
      yaw_deg: 45.0
      first:
      - 0.48
      - -0.1
      ramp_iterations:
      - 100
      - 300
  table:
    height:
    - 0.5
    - 0.55
    near_edge_x: 0.26
    thickness: 0.04
    depth: 0.7
    width: 1.0
    friction: 0.5
  hand:
    half_size:
    - 0.045
    - 0.006
    - 0.03
    pos:
    - 0.11
    - 0.0
    - 0.0
variant:
  name: privileged
  label: Privileged
  policy_terms:
  - projected_gravity
  - ang_vel
  - q_rel
  - qd
  - last_action
  - object_state
  history: 5
  se_feedback: false
  learner: ppo
  teacher_variant: null
  dagger: null
  variable_stiffness: false
  stiffness_logit_init: 2.0
robot:
  name: g1
  mjcf: null
  action_scale: 0.25
  decimation: 4
  self_collision: true
  option:
    timestep: 0.005
    integrator: implicitfast
    solver: newton
    cone: pyramidal
    iterations: 10
    ls_iterations: 20
  floor_friction: 1.0
  max_qvel: 1000.0
  joints:
  - match: .*_hip_pitch_joint
    kp: 100.0
    kd: 2.0
    armature: 0.01018
    effort: 88.0
  - match: .*_hip_roll_joint
    kp: 100.0
    kd: 2.0
    armature: 0.0251
    effort: 139.0
  - match: .*_hip_yaw_joint
    kp: 100.0
    kd: 2.0
    armature: 0.01018
    effort: 88.0
  - match: .*_knee_joint
    kp: 150.0
    kd: 4.0
    armature: 0.0251
    effort: 139.0
  - match: .*_ankle_(pitch|roll)_joint
    kp: 40.0
    kd: 2.0
    armature: 0.00722
    effort: 50.0
  - match: waist_yaw_joint
    kp: 150.0
    kd: 4.0
    armature: 0.01018
    effort: 88.0
  - match: waist_(roll|pitch)_joint
    kp: 150.0
    kd: 4.0
    armature: 0.00722
    effort: 50.0
  - match: .*_shoulder_.*_joint
    kp: 40.0
    kd: 1.0
    armature: 0.00361
    effort: 25.0
  - match: .*_elbow_joint
    kp: 40.0
    kd: 1.0
    armature: 0.00361
    effort: 25.0
  - match: .*_wrist_roll_joint
    kp: 20.0
    kd: 0.5
    armature: 0.00361
    effort: 25.0
  - match: .*_wrist_(pitch|yaw)_joint
    kp: 10.0
    kd: 0.25
    armature: 0.00425
    effort: 5.0
  default_pose:
    base_height: 0.76
    joints:
      .*_hip_pitch_joint: -0.312
      .*_knee_joint: 0.669
      .*_ankle_pitch_joint: -0.363
      .*_elbow_joint: 0.6
      .*_shoulder_pitch_joint: 0.2
      left_shoulder_roll_joint: 0.2
      right_shoulder_roll_joint: -0.2
  feet:
  - left_ankle_roll_link
  - right_ankle_roll_link
  fall_bodies:
  - pelvis
  - torso_link
algo:
  name: ppo
  steps_per_env: 24
  num_epochs: 5
  num_minibatches: 4
  gamma: 0.99
  lam: 0.95
  clip: 0.2
  entropy_coef: 0.001
  value_coef: 1.0
  max_grad_norm: 1.0
  lr: 0.0003
  schedule: adaptive
  desired_kl: 0.015
  adaptive_from: 301
  min_lr: 1.0e-05
  init_noise_std: 0.5
  init_action_mean:
    waist_yaw_joint: 1.41
    waist_roll_joint: -2.08
    waist_pitch_joint: 0.4
    right_shoulder_pitch_joint: -2.25
    right_shoulder_roll_joint: -1.35
    right_shoulder_yaw_joint: 0.47
    right_elbow_joint: -0.35
    right_wrist_roll_joint: -1.75
    right_wrist_pitch_joint: 0.66
    right_wrist_yaw_joint: -0.72
  kickstart: null
  critic_warmup_iterations: 0
  actor_hidden:
  - 1024
  - 512
  - 256
  critic_hidden:
  - 1024
  - 512
  - 256
  normalizer_eps: 0.01
logger:
  name: none
  mode: null
  project: null
  entity: null
device_resolved: cpu
history:
- iteration: 250
  changed:
    train.iterations:
    - 250
    - 500
- iteration: 300
  forked_from: ~/blinddex-runs/snap/s6_it300
  commit: d896c0437da9629d59b1f3ecd6719a7c401f02ec
  changed:
    algo.adaptive_from:
    - 800
    - 301
    algo.min_lr:
    - 0.0001
    - 1.0e-05
    fork_from:
    - null
    - ~/blinddex-runs/snap/s6_it300
    run_dir:
    - ~/blinddex-runs/suitcase/privileged/s6_seed0
    - ~/blinddex-runs/suitcase/privileged/s8_seed0
- iteration: 500
  forked_from: ~/blinddex-runs/snap/s8_it500
  commit: d896c0437da9629d59b1f3ecd6719a7c401f02ec
  changed:
    fork_from:
    - ~/blinddex-runs/snap/s6_it300
    - ~/blinddex-runs/snap/s8_it500
    run_dir:
    - ~/blinddex-runs/suitcase/privileged/s8_seed0
    - ~/blinddex-runs/suitcase/privileged/s10_seed0
    task.rewards.lift_load.weight:
    - null
    - 10.0
    train.iterations:
    - 500
    - 700
