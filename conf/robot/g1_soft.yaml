# @package robot
# The G1 with mjlab 1.6.0's armature-derived gains (omega = 2*pi*10 Hz, zeta = 2: Kp = I*omega^2,
# Kd = 2*zeta*I*omega, as mjlab's G1 asset computes them). About 2.5x softer than conf/robot/g1.yaml: a fixed PD target cannot
# hold the robot up with them (it collapses in < 2 s), only a policy can. Use: robot=g1_soft.
defaults:
  - /schema/robot/robot@_here_
  - g1
  - _self_
name: g1_soft
joints:
  - {match: '.*_hip_pitch_joint',      kp: 40.18, kd: 2.558, armature: 0.01018, effort: 88.0}
  - {match: '.*_hip_roll_joint',       kp: 99.10, kd: 6.309, armature: 0.02510, effort: 139.0}
  - {match: '.*_hip_yaw_joint',        kp: 40.18, kd: 2.558, armature: 0.01018, effort: 88.0}
  - {match: '.*_knee_joint',           kp: 99.10, kd: 6.309, armature: 0.02510, effort: 139.0}
  - {match: '.*_ankle_(pitch|roll)_joint', kp: 28.50, kd: 1.814, armature: 0.00722, effort: 50.0}
  - {match: 'waist_yaw_joint',         kp: 40.18, kd: 2.558, armature: 0.01018, effort: 88.0}
  - {match: 'waist_(roll|pitch)_joint', kp: 28.50, kd: 1.814, armature: 0.00722, effort: 50.0}
  - {match: '.*_shoulder_.*_joint',    kp: 14.25, kd: 0.907, armature: 0.00361, effort: 25.0}
  - {match: '.*_elbow_joint',          kp: 14.25, kd: 0.907, armature: 0.00361, effort: 25.0}
  - {match: '.*_wrist_roll_joint',     kp: 14.25, kd: 0.907, armature: 0.00361, effort: 25.0}
  - {match: '.*_wrist_(pitch|yaw)_joint', kp: 16.78, kd: 1.068, armature: 0.00425, effort: 5.0}
