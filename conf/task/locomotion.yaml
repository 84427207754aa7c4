# IMU-free walking with push recovery (paper: "IMU-Free Walking and Push Recovery").
# The paper does not publish its reward weights; these follow the G1 velocity tasks of Isaac Lab / mjlab
# (scale=workstation raises linear tracking to mjlab's 2.0: conf/scale_task/).
# Rewards are summed as weight * term * dt (dt = 0.02 s), so weights are "per second".
defaults:
  - /schema/task/locomotion@_here_
  - _self_
name: locomotion
episode_s: 20.0            # time-out (truncation, bootstrapped)
train_episode_s: null      # training episodes' time-out (s) when set; null = episode_s (evaluation and
                           # rendering always run episode_s)
iterations: 5000           # paper: locomotion policies train for 5000 PPO iterations
soft_joint_limit: 0.9      # joint_pos_limits penalizes leaving the central 90 % of each joint's range

commands:                  # uniform velocity commands in the heading frame
  lin_vel_x: [-1.0, 1.0]   # m/s
  lin_vel_y: [-0.5, 0.5]   # m/s
  ang_vel_z: [-1.0, 1.0]   # rad/s
  standing_prob: 0.1       # fraction of commands that are exactly zero (stand still)

events:                    # interval events, per environment, before the physics; null switches one off
  resample_command: {interval_s: [10.0, 10.0]}   # new commands (as at reset) every 10 s
  push:                    # impulse pushes: a random change of the pelvis's horizontal velocity
    interval_s: [1.0, 3.0] # time between pushes, uniform (mjlab: every 1-3 s)
    max_vel_xy: 0.5        # m/s, uniform in [-0.5, 0.5] per axis (mjlab)
    ramp_iterations: ${curriculum.push_ramp_iterations}   # training curriculum (conf/train.yaml), null = off

init:
  joint_pos_noise: 0.1     # rad, uniform around q_default
  base_vel_noise: 0.1      # m/s and rad/s, uniform, all 6 base velocity components

soft_terminations: ${curriculum.soft_terminations}   # training only: terminations as penalties or with
                           # ramped thresholds (conf/train.yaml); null = every termination in full
terminations:              # falls; each is reported per episode as ended_by/<name>
  fall: {max_tilt_deg: 70.0, min_base_height: 0.35}   # pelvis tilt from upright (deg), pelvis height (m)
  body_floor_contact: {bodies: [pelvis, torso_link], min_force: 1.0}  # N; bodies need floor contact sensors
                                                                       # (robot.fall_bodies)

noise:                     # uniform observation noise on the actor's input (half-width, term units)
  projected_gravity: 0.05
  ang_vel: 0.2
  q_rel: 0.01
  qd: 1.5

domain_randomization:      # resampled per environment at every reset
  mass_scale: [0.9, 1.1]   # every link's mass times U[0.9, 1.1]
  friction: [0.4, 1.2]     # sliding friction of all geoms (floor and robot)
  motor_strength: [0.9, 1.1]  # Kp and Kd of each actuator times U[0.9, 1.1]

rewards:
  # Weights follow Isaac Lab's G1 flat-velocity configuration (the closest public G1 recipe); the
  # termination penalty is what makes falling worse than any run of per-step penalties.
  track_lin_vel_xy: {weight: 1.0, std: 0.5}   # heading-frame xy velocity
  track_ang_vel_z: {weight: 2.0, std: 0.5}    # world yaw rate
  lin_vel_z: {weight: -0.2}
  ang_vel_xy: {weight: -0.05}
  flat_orientation: {weight: -1.0}
  joint_torques: {weight: -1.5e-7}
  joint_acc: {weight: -1.25e-7}
  action_rate: {weight: -0.005}
  joint_pos_limits: {weight: -1.0}
  upper_body_deviation: {weight: -0.1}        # waist and arms stay near the default pose
  feet_air_time: {weight: 0.25, threshold: 0.4}
  termination: {weight: -200.0}               # x dt = -4 per fall
  alive: {weight: 0.0}                        # off; a constant bonus is an alternative to the penalty
