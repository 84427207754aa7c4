# Suitcase lifting (paper: "Gentle Blind Manipulation (Suitcase)"): find a slender case on a table by touch,
# feel for its recessed top handle, insert the right hand under the bar and lift the case clear of the table
# without tipping it over. The paper does not publish its weights or thresholds; the values below are this
# project's first choice (issue 18; not yet tuned by training). Rewards are summed as weight * term * dt
# (dt = 0.02 s): weights are "per second".
defaults:
  - /schema/task/suitcase@_here_
  - _self_
name: suitcase
episode_s: 8.0             # paper: 8 s episodes
train_episode_s: null      # training episodes' time-out (s) when set; null = episode_s (evaluation and
                           # rendering always run episode_s)
iterations: 6000           # paper: suitcase policies train for 6000 PPO iterations
soft_joint_limit: 0.9
torso_body: torso_link     # the frame of the case's pose and size (estimator target, privileged state)
# Success (paper: "lift the suitcase clear of the table"; our thresholds): the case's bottom >= 3 cm above the
# table top, not touching the table, upright, for >= 0.5 s without a break.
success_lift_m: 0.03
success_hold_s: 0.5
tip_deg: 30.0              # tilted past this from upright = tipped (tipping_pct; the suitcase_tilt termination)

case:                      # src/blinddex/envs/tasks/suitcase/scene.py: the geometry; the ranges: typical drill cases
  length: [0.38, 0.45]     # m along the handle's bar, uniform per environment at every reset
  height: [0.30, 0.35]     # m
  thickness: [0.10, 0.13]  # m, front to back: the case is slender and tips easily towards or away from the robot
  mass: [2.0, 4.0]         # kg; inertia follows as a solid box of the drawn size
  recess_depth: 0.04       # m: the recess under the bar (typical 30-40 mm); 18 mm clear under the 22 mm bar
  recess_span: 0.11        # m: the bar's free length (typical 100-120 mm)
  bar_radius: 0.011        # m (a 22 mm bar), its top flush with the case's top
  friction: 0.5            # hard plastic
  # Spawn (paper: a 0.2 m x 0.2 m region and ±45° yaw): the centre ahead of the robot and in front of its right
  # arm; yaw 0 = broad faces towards the robot, the bar running left-right.
  # The near limit: at 45° yaw the largest case reaches 0.205 m towards the robot from its centre; x >= 0.48
  # keeps it 1.5 cm inside the table's near edge (tested: never overhanging either edge, never touching the
  # robot).
  # Reach (scripts/suitcase_reach.py; tests/test_suitcase_defects.py fails if any corner is out of reach): the
  # pelvis and legs at the standing start, the waist and right arm solved to lay the plate flat at the centre
  # of the gap under the bar. The square was y [-0.25, -0.05] (to the right of the right shoulder, y = -0.10)
  # with tables from 0.45 m: its far corners were out of reach for low gaps: x 0.68, y -0.25, gap at 0.72 m by
  # 9.6 cm, gap at 0.77 m by 3.9 cm; x 0.68, y -0.05, gap at 0.72 m had nothing to spare. Moved 10 cm left (and
  # table.height's low limit up 5 cm), the square keeps the paper's size and yaw and every corner is reached
  # with >= 1.5 cm to spare (the tightest: x 0.68, y -0.15, gap at 0.77 m).
  spawn:
    x: [0.48, 0.68]
    y: [-0.15, 0.05]       # was [-0.25, -0.05]
    yaw_deg: 45.0
    # Training curriculum (conf/train.yaml `curriculum.spawn_ramp_iterations`, null = off): before `start` every
    # case stands at `first`, unrotated: the square's near edge, in front of the right shoulder (y = -0.10), the
    # nearest and straightest reach; the square and the yaw range then grow linearly around it to the full ones
    # at `full`. Evaluation always uses the full ones.
    first: [0.48, -0.10]
    ramp_iterations: ${curriculum.spawn_ramp_iterations}

table:                     # a mocap body: its height is state, drawn at every reset
  # Heights: the standing G1's hands (elbows bent) hang at 0.6-0.75 m, 0.1-0.25 m ahead of the pelvis: a top at
  # <= 0.55 m clears them; the handle ends up at 0.80-0.90 m (the hands' height, a lean forward away).
  height: [0.50, 0.55]     # m, the top surface; was [0.45, 0.55]: from 0.45 m the gap under the bar (0.72 m)
                           # was out of the right hand's reach at the spawn's far corner (case.spawn)
  near_edge_x: 0.26        # m ahead of the starting pelvis: the thighs reach 0.16 m standing; at 0.20 the
                           # knees of a sagging robot hit the edge in 90 % of the first episodes
  thickness: 0.04          # m, a slab without legs: the knees fit under it
  depth: 0.7               # m: the far edge (0.96 m) beyond the farthest corner of a case (0.68 + 0.205 m)
  width: 1.0
  friction: 0.5

hand:                      # the G1's hands replaced by flat box plates ("plastic rectangles")
  half_size: [0.045, 0.006, 0.03]   # m: 9 cm long (along the wrist), 12 mm thin, 6 cm wide
  pos: [0.11, 0.0, 0.0]             # centre in the wrist-yaw link's frame (where the hand capsule was)

init:
  joint_pos_noise: 0.05
  base_vel_noise: 0.05

# Balance assist (conf/train.yaml `curriculum.balance_assist`, null = off): during training a harness, a torque on
# the pelvis toward upright and an upward force below standing height, fading to 0 over its ramp
# (src/blinddex/envs/assist.py); evaluation and rendering never.
balance_assist: ${curriculum.balance_assist}   # {tilt_stiffness, height_stiffness, ramp_iterations} or null

soft_terminations: ${curriculum.soft_terminations}   # training only: terminations as penalties or with
                           # ramped thresholds (conf/train.yaml); null = every termination in full
terminations:              # paper: falls, both feet off the ground, foot sliding, joint velocity, suitcase tilt,
                           # illegal body / table contacts
  fall: {max_tilt_deg: 45.0, min_base_height: 0.5}
  feet_off_ground: {max_s: 0.1}    # s with neither foot on the floor (a hop onto the toes is not a step)
  foot_slide: {max_speed: 1.0}     # m/s, a foot on the floor sliding (its frame's horizontal speed between two
                                   # steps in contact; random exploration at std 0.5 reaches 0.75 in 1 % of steps)
  # Joint velocity (rad/s): per_joint patterns (regular expressions over the joint names, first match) and
  # max_qd for the rest. N(0, 1) actions (the initial exploration std) from standing, until another termination,
  # 256 envs: the wrists (kp 10-20) reached 30 rad/s, the shoulders and elbows (kp 40) 30, the hip yaws 27, the
  # other joints 26; one limit of 25 ended 10 % of those episodes (and 65-88 % of late training episodes, by the
  # wrists). These limits (~1.5x those speeds; 25 elsewhere) end 0 of 64 (test) and 2 of 256.
  joint_velocity:
    max_qd: 25.0
    per_joint: {'.*_wrist_.*': 45.0, '.*_(shoulder_.*|elbow)_joint': 45.0, '.*_hip_yaw_joint': 40.0}
  suitcase_tilt: {}                # tilted past tip_deg
  suitcase_drop: {}                # the case's centre below the table top (pushed off)
  illegal_table_contact: {}        # any robot part but the hands (the wrist-pitch links and the plates, as in
  illegal_case_contact: {}         # src/blinddex/envs/tasks/suitcase/scene.py HAND_ROOTS) touching the table / case
  illegal_ground_contact: {}       # any robot part but the feet touching the floor

noise:
  projected_gravity: 0.05
  ang_vel: 0.2
  q_rel: 0.01
  qd: 1.5

domain_randomization:      # robot and floor (the case: see case.*)
  mass_scale: [0.9, 1.1]
  friction: [0.4, 1.2]
  motor_strength: [0.9, 1.1]

rewards:
  hand_to_handle: {weight: 2.0, std: 0.3}   # right hand towards the gap under the bar (felt from the start)
  hand_in_gap: {weight: 4.0, std: 0.04}     # the same, narrow: in the gap
  hand_alignment: {weight: 2.0, std: 0.1}   # near the gap: the plate flat and across the bar (insertion)
  handle_contact: {weight: 4.0}             # the right hand touches the bar (from_below: true -- only from below,
                                            # inserted: not resting on its top)
  lift: {weight: 10.0, target_m: 0.1}       # with the bar in hand: the case's bottom up to 10 cm above the table
  lift_load: null           # off; e.g. {weight: 10.0}: with the bar touched from below, the share of the case's
                            # weight off the table (0 standing, 1 clear): pays a lift's start, where `lift` pays 0
  case_upright: {weight: -10.0}             # 1 - cos(tilt): gentle, do not tip the case
  joint_pose: null          # pose prior, off: exp(-sum (q - q_default - offset)^2 / std^2) over the named joints,
                            # e.g. {weight: 5.0, std: 1.0, pose: {right_knee_joint: 0.5}, fade_iterations: [250, 500]}
                            # (fade_iterations: full weight before start, 0 from full on and outside training)
  alive: {weight: 5.0}                      # survival bonus (as football: standing must pay)
  lin_vel_z: {weight: -0.5}
  ang_vel_xy: {weight: -0.05}
  flat_orientation: {weight: -2.0}
  joint_torques: {weight: -1.5e-7}
  joint_acc: {weight: -2.5e-7}
  action_rate: {weight: -0.01}
  joint_pos_limits: {weight: -1.0}
  upper_body_deviation: {weight: 0.0}       # the arms must move: not penalized here
  termination: {weight: -200.0}
