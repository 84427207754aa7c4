seed: 0
runs_root: runs
run_dir: ~/blinddex-runs/football/blind_se/b6_seed0
force: false
teacher: ~/blinddex-runs/football/privileged/r22_seed0
init_from: ~/blinddex-runs/snap/d1_final
init_from_parts:
- actor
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
  iterations: 400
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
  spawn_ramp_iterations: null
  soft_terminations: null
  start_on_object: null
  object_damping: null
  balance_assist: null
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
  name: football
  episode_s: 6.0
  train_episode_s: null
  iterations: 5000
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
    foot_above_ball:
      weight: 5.0
      std: 0.2
      target_height: 0.11
    foot_ball_contact:
      weight: 10.0
      min_sole_height: 0.05
    foot_ball_approach:
      weight: 10.0
      std: 0.3
    foot_lift_near_ball: null
    joint_pose: null
    alive:
      weight: 1.0
    support_foot_motion:
      weight: -1.0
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
    illegal_ball_contact: {}
    illegal_ground_contact: {}
    ball_displacement:
      max_distance: 0.5
    ball_force:
      max_force: 250.0
    support_foot_motion:
      max_distance: 0.15
  soft_terminations: null
  events: {}
  balance_assist: null
  success_contact_s: 1.0
  kick_foot: right_ankle_roll_link
  support_foot: left_ankle_roll_link
  torso_body: torso_link
  sole_offset:
  - 0.04
  - 0.0
  - -0.034
  ball:
    radius: 0.11
    mass:
    - 0.41
    - 0.45
    friction:
    - 0.5
    - 0.8
    torsional_friction: 0.005
    rolling_friction:
    - 0.001
    - 0.005
    solref_timeconst: 0.03
    dampratio:
    - 0.25
    - 0.4
    spawn:
      x:
      - 0.27
      - 0.57
      y:
      - -0.32
      - 0.08
      first:
      - 0.27
      - -0.12
      ramp_iterations: null
    on_foot:
      hip_pitch:
      - -1.12
      - -1.02
      knee:
      - 0.25
      - 0.8
      hip_roll:
      - -0.1
      - 0.1
      ball_offset: 0.0
    start_on_foot: null
    slow_ball: null
    slow_ball_gate: null
variant:
  name: blind_se
  label: Blind+SE
  policy_terms:
  - projected_gravity
  - ang_vel
  - q_rel
  - qd
  - last_action
  history: 5
  se_feedback: true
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
  lr: 0.0001
  schedule: adaptive
  desired_kl: 0.015
  adaptive_from: 1
  min_lr: 1.0e-05
  init_noise_std: 0.15
  init_action_mean: null
  kickstart:
    coef: 1.0
    ramp_iterations:
    - 400
    - 500
  critic_warmup_iterations: 10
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
init_from_resolved:
  path: ~/blinddex-runs/snap/d1_final/checkpoint.pt
  task: football
  variant: distilled
  iteration: 500
  frames: 3072000
  commit: 2f81943cda6d7691b790a8db5c357a5fc4f188a2
  parts:
  - actor
  actor:
    copied:
    - projected_gravity
    - ang_vel
    - q_rel
    - qd
    - last_action
    folded: []
    left_out: []
    zero:
    - se_estimate
  action_std: this run's algo.init_noise_std (a DAgger student never trains its std)
history:
- iteration: 200
  changed:
    train.iterations:
    - 200
    - 400
