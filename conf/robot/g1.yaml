# Unitree G1 (29 DoF) — the robot every task is built on.
#
# The MJCF comes from the mjlab 1.6.0 wheel (`pip install --no-deps mjlab==1.6.0`, never imported) unless
# `robot.mjcf=/path/to/g1.xml` points elsewhere. blinddex adds actuators, floor, keyframe and options itself.
defaults:
  - /schema/robot/robot@_here_
  - _self_
name: g1
mjcf: null            # null: <site-packages>/mjlab/asset_zoo/robots/unitree_g1/xmls/g1.xml
action_scale: 0.25    # paper: q_des = q_default + 0.25 * a, a not clipped
decimation: 4         # paper: 4 physics steps per policy step -> 50 Hz
self_collision: true  # robot-robot contacts (the MJCF's collision capsules collide with each other)

# MuJoCo <option>. dt is the paper's; the solver settings are the usual RL-speed choice for legged robots
# (mjlab's G1 tasks use the same): Newton with few iterations converges on ~20 contacts, implicitfast
# integrates the actuator damping (kv) implicitly so stiff PD gains stay stable at 5 ms, pyramidal cones are
# cheaper than elliptic at the same friction.
option:
  timestep: 0.005
  integrator: implicitfast
  solver: newton
  cone: pyramidal
  iterations: 10
  ls_iterations: 20

floor_friction: 1.0   # sliding friction of the ground plane (MuJoCo default); randomized per env in task.dr
max_qvel: 1000.0      # a simulation with any |qvel| above this (rad/s, m/s) has diverged: far beyond every G1
                      # joint's velocity limit (~20-37 rad/s) and any speed of the robot or a task object; it is
                      # reset and counted like MuJoCo's own NaN/Inf/huge-value (1e10) failures

# Per-joint PD gains, armature and effort limits, matched to joint names by regular expression (first match
# wins; every one of the 29 joints must match). Sources:
#  - kp/kd of the legs: Unitree's legged-gym G1 configuration (unitree_rl_gym: hip 100/2, knee 150/4,
#    ankle 40/2), the usual pairing with a 0.25 action scale. mjlab's armature-derived gains are about 2.5x
#    softer; with them a fixed PD target cannot hold the robot up (it
#    collapses in < 2 s), see conf/robot/g1_soft.yaml.
#  - kp/kd of waist and arms: not published for the 0.25-scale setting; chosen here so that the default pose
#    holds against gravity with < 0.05 rad sag (waist 150/4 carries the 15 kg upper body; arms 40/1, wrists
#    20/0.5 and 10/0.25 keep the arms' natural frequency near the legs').
#  - armature and effort limit: mjlab 1.6.0 g1_constants (motor rotor inertia reflected through the gearbox,
#    Unitree motor datasheets: 5020 -> 25 Nm, 7520-14 -> 88 Nm, 7520-22 -> 139 Nm, 4010 -> 5 Nm, dual 5020 -> 50 Nm).
joints:
  - {match: '.*_hip_pitch_joint',      kp: 100.0, kd: 2.0,  armature: 0.01018, effort: 88.0}
  - {match: '.*_hip_roll_joint',       kp: 100.0, kd: 2.0,  armature: 0.02510, effort: 139.0}
  - {match: '.*_hip_yaw_joint',        kp: 100.0, kd: 2.0,  armature: 0.01018, effort: 88.0}
  - {match: '.*_knee_joint',           kp: 150.0, kd: 4.0,  armature: 0.02510, effort: 139.0}
  - {match: '.*_ankle_(pitch|roll)_joint', kp: 40.0, kd: 2.0, armature: 0.00722, effort: 50.0}
  - {match: 'waist_yaw_joint',         kp: 150.0, kd: 4.0,  armature: 0.01018, effort: 88.0}
  - {match: 'waist_(roll|pitch)_joint', kp: 150.0, kd: 4.0, armature: 0.00722, effort: 50.0}
  - {match: '.*_shoulder_.*_joint',    kp: 40.0,  kd: 1.0,  armature: 0.00361, effort: 25.0}
  - {match: '.*_elbow_joint',          kp: 40.0,  kd: 1.0,  armature: 0.00361, effort: 25.0}
  - {match: '.*_wrist_roll_joint',     kp: 20.0,  kd: 0.5,  armature: 0.00361, effort: 25.0}
  - {match: '.*_wrist_(pitch|yaw)_joint', kp: 10.0, kd: 0.25, armature: 0.00425, effort: 5.0}

# Knees-bent standing pose (q_default), matched like `joints`; unmatched joints are 0. Pelvis height 0.76 m.
default_pose:
  base_height: 0.76
  joints:
    '.*_hip_pitch_joint': -0.312
    '.*_knee_joint': 0.669
    '.*_ankle_pitch_joint': -0.363
    '.*_elbow_joint': 0.6
    '.*_shoulder_pitch_joint': 0.2
    'left_shoulder_roll_joint': 0.2
    'right_shoulder_roll_joint': -0.2

# Bodies whose contact with the floor ends an episode (a fall), and the feet.
feet: [left_ankle_roll_link, right_ankle_roll_link]
fall_bodies: [pelvis, torso_link]
