seed: 0
runs_root: runs
run_dir: ~/blinddex-runs/skateboard/privileged/k6_seed0
force: false
teacher: null
init_from: null
init_from_parts:
- actor
- critic
fork_from: null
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
  iterations: 500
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
    contact_timing:
      param: max_first_touch_s
      start_value: 13.0
      ramp_iterations:
      - 200
      - 500
    illegal_board_contact:
      penalty: -0.01
      until_iteration: 300
  start_on_object:
    share: 0.5
    ramp_iterations:
    - 150
    - 400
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
  name: skateboard
  episode_s: 12.0
  train_episode_s: null
  iterations: 8000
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
    feet_on_bolts:
      weight: 4.0
      std: 0.15
    feet_near_bolts:
      weight: 2.0
      std: 0.5
    torso_over_board:
      weight: 1.0
      std: 0.5
    feet_on_deck:
      weight: 4.0
    deck_level:
      weight: -2.0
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
      weight: -0.1
    termination:
      weight: -200.0
  terminations:
    fall:
      max_tilt_deg: 45.0
      min_base_height: 0.5
    illegal_board_contact: {}
    illegal_ground_contact: {}
    board_force:
      max_force: 600.0
    board_displacement:
      max_distance: 1.0
    board_tilt:
      max_tilt_deg: 30.0
    board_slip:
      max_speed: 0.5
    foot_lift:
      max_flight_s: 0.1
    contact_timing:
      max_first_touch_s: 4.0
  soft_terminations:
    contact_timing:
      param: max_first_touch_s
      start_value: 13.0
      ramp_iterations:
      - 200
      - 500
    illegal_board_contact:
      penalty: -0.01
      until_iteration: 300
  events: {}
  balance_assist:
    tilt_stiffness: 300.0
    height_stiffness: 3000.0
    ramp_iterations:
    - 250
    - 500
  success_mount_s: 2.0
  torso_body: torso_link
  sole_offset:
  - 0.04
  - 0.0
  - -0.034
  board:
    flat_length: 0.47
    width: 0.21
    thickness: 0.015
    kick_length: 0.07
    kick_deg: 18.0
    deck_mass: 1.0
    deck_friction: 1.0
    wheelbase: 0.4
    truck_mass: 0.5
    truck_drop: 0.07
    tilt_limit: 0.1
    tilt_stiffness: 100.0
    tilt_damping: 10.0
    rake_deg: 45.0
    wheel_radius: 0.03
    wheel_width: 0.044
    wheel_mass: 0.2
    track: 0.2
    wheel_friction: 0.9
    wheel_damping: 0.0001
    spawn:
      x:
      - 0.6
      - 0.8
      y:
      - -0.25
      - 0.25
      yaw_deg: 22.5
      first:
      - 0.6
      - 0.0
      ramp_iterations:
      - 100
      - 300
    randomize:
      mass_scale:
      - 0.8
      - 1.2
      deck_friction:
      - 0.7
      - 1.2
      tilt_stiffness_scale:
      - 0.6
      - 1.5
    on_deck:
      hip_pitch:
      - -0.8
      - -0.7
      knee:
      - 0.3
      - 0.5
      hip_roll:
      - -0.05
      - 0.05
      sole_from_centre: -0.12
      both_feet: 0.5
      stride: 0.24
      half_width: 0.04
      crouch: 0.03
    start_on_deck:
      share: 0.5
      ramp_iterations:
      - 150
      - 400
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
  init_action_mean: null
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
