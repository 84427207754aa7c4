# Skateboard mounting (paper: "Blind Skateboard Mounting"): find a randomly placed skateboard by feel and step
# onto it with both feet over the bolts. The paper does not publish its weights or thresholds; the values below
# are this project's first choice (issue 17; not yet tuned by training). Rewards are summed as
# weight * term * dt (dt = 0.02 s): weights are "per second".
defaults:
  - /schema/task/skateboard@_here_
  - _self_
name: skateboard
episode_s: 12.0            # paper: 12 s episodes
train_episode_s: null      # training episodes' time-out (s) when set; null = episode_s (evaluation and
                           # rendering always run episode_s)
iterations: 8000           # paper: skateboard policies train for 8000 PPO iterations
soft_joint_limit: 0.9
success_mount_s: 2.0       # paper: success = both feet on the deck at the same time for >= 2 s
torso_body: torso_link     # the frame of the board's pose (estimator target, privileged state)
sole_offset: [0.04, 0.0, -0.034]   # centre of the sole in the ankle-roll link's frame (as football)

board:                     # the model (src/blinddex/envs/tasks/skateboard/scene.py, BoardCfg: each value's source)
  flat_length: 0.47        # m; with the kicks and round ends the deck is 0.80 m long
  width: 0.21
  thickness: 0.015
  kick_length: 0.07
  kick_deg: 18.0
  deck_mass: 1.0           # kg; total with trucks and wheels 2.8 kg (DHAL's parts)
  deck_friction: 1.0
  wheelbase: 0.40
  truck_mass: 0.5
  truck_drop: 0.07
  tilt_limit: 0.1
  tilt_stiffness: 100.0
  tilt_damping: 10.0
  rake_deg: 45.0
  wheel_radius: 0.03
  wheel_width: 0.044
  wheel_mass: 0.2
  track: 0.20
  wheel_friction: 0.9
  wheel_damping: 1.0e-4
  # Spawn: the board's centre in a 0.2 m (forward) x 0.5 m (sideways) rectangle (paper), yaw uniform in
  # ±22.5° (paper). The near edge: the board's rear end reaches 0.41 m behind its centre at 22.5° yaw and the
  # toes stand at x = 0.14 m, so a centre at x >= 0.6 never touches the robot at reset (tested).
  spawn:
    x: [0.6, 0.8]
    y: [-0.25, 0.25]
    yaw_deg: 22.5
    # Training curriculum (conf/train.yaml `curriculum.spawn_ramp_iterations`, null = off): before `start` every
    # board lies at `first`, straight: the rectangle's near edge, centred ahead of the robot (its bolts at x 0.4
    # and 0.8, on the line between the feet); the rectangle and the yaw range then grow linearly around it to the
    # paper's at `full`. Evaluation always uses the full ones.
    first: [0.6, 0.0]
    ramp_iterations: ${curriculum.spawn_ramp_iterations}
  # Reverse curriculum (conf/train.yaml `curriculum.start_on_object`, null = off): a share of the training resets
  # starts with the right leg raised in a pose drawn from these offsets to q_default (rad; the ankle pitch takes
  # -(hip_pitch + knee): the sole level in pitch; checked against the joint limits) and the board, straight, right
  # under it: the sole over the deck's axis, sole_from_centre from its centre (behind it: between the rear bolt and
  # the middle, clear of the tail's kick under the heel), hovering 1-4 cm above the deck's top, 0.29-0.38 m ahead of the pelvis, touching
  # nothing. The PD targets hold that whole start pose until the policy's first action: held as a constant action,
  # the sole is on the deck within 0.2 s; with the training harness every such episode runs 1 s, without it every
  # one falls within 1 s (measured, 64 starts).
  on_deck:
    hip_pitch: [-0.8, -0.7]
    knee: [0.3, 0.5]
    hip_roll: [-0.05, 0.05]
    sole_from_centre: -0.12
    # The two-foot start (src/blinddex/envs/tasks/skateboard/stance.py): this share of those starts stands on the
    # deck with both feet instead, in a split stance solved once on the model: the left sole stride / 2 ahead of
    # the standing soles' x, the right one as far behind, each half_width from the pelvis's y (the standing soles
    # are 0.12 m out, over a 0.21 m deck's edges), flat, 1 cm above the deck's top, the pelvis raised by the deck's
    # height less `crouch`; the board straight under the soles' midpoint (each sole 8 cm inside its bolt).
    both_feet: 0.0
    stride: 0.24
    half_width: 0.04
    crouch: 0.03
  start_on_deck: ${curriculum.start_on_object}   # {share, ramp_iterations} or null (training only)
  randomize:               # per environment, at every reset
    mass_scale: [0.8, 1.2]          # one scale for deck, trucks and wheels (inertias follow)
    deck_friction: [0.7, 1.2]       # grip tape, worn to new
    tilt_stiffness_scale: [0.6, 1.5]   # bushings, soft to hard

init:
  joint_pos_noise: 0.05
  base_vel_noise: 0.05

# Balance assist (conf/train.yaml `curriculum.balance_assist`, null = off): during training a harness, a torque on
# the pelvis toward upright and an upward force below standing height, fading to 0 over its ramp
# (src/blinddex/envs/assist.py); evaluation and rendering never.
balance_assist: ${curriculum.balance_assist}   # {tilt_stiffness, height_stiffness, ramp_iterations} or null

soft_terminations: ${curriculum.soft_terminations}   # training only: terminations as penalties or with
                           # ramped thresholds (conf/train.yaml); null = every termination in full
terminations:
  fall: {max_tilt_deg: 45.0, min_base_height: 0.5}
  illegal_board_contact: {}      # any robot part but the feet touching the board (deck, trucks, wheels)
  illegal_ground_contact: {}     # any robot part but the feet touching the floor
  board_force: {max_force: 600.0}        # N, one foot on the deck: stamping (body weight is 327 N)
  board_displacement: {max_distance: 1.0}  # m from where the board was placed: kicked away
  board_tilt: {max_tilt_deg: 30.0}       # the deck flipped or on its edge
  board_slip: {max_speed: 0.5}           # m/s, a sole sliding over the deck (the paper's "foot-board sliding")
  # The paper names foot-lift and contact-timing constraints without defining them; our reading:
  foot_lift: {max_flight_s: 0.1}         # s with neither foot on the floor or the board: no jumping on
  contact_timing: {max_first_touch_s: 4.0}   # s: the board must be touched within the first third of the episode

noise:
  projected_gravity: 0.05
  ang_vel: 0.2
  q_rel: 0.01
  qd: 1.5

domain_randomization:      # robot and floor (the board: see board.randomize; its masses are set there)
  mass_scale: [0.9, 1.1]
  friction: [0.4, 1.2]
  motor_strength: [0.9, 1.1]

rewards:
  feet_on_bolts: {weight: 4.0, std: 0.15}    # soles over the two bolts (either foot forward): the precise kernel
  feet_near_bolts: {weight: 2.0, std: 0.5}   # the same, wide: at the start (soles ~0.5 m from the bolts) it pays
                                             # exp(-1) = 0.37 where the precise kernel pays 1e-5
  torso_over_board: {weight: 1.0, std: 0.5}  # the torso centred above the deck (starts ~0.7 m away)
  feet_on_deck: {weight: 4.0}                # both feet on the deck, off the floor
  deck_level: {weight: -2.0}                 # keep the deck level
  joint_pose: null          # pose prior, off: exp(-sum (q - q_default - offset)^2 / std^2) over the named joints,
                            # e.g. {weight: 5.0, std: 1.0, pose: {right_knee_joint: 0.5}, fade_iterations: [250, 500]}
                            # (fade_iterations: full weight before start, 0 from full on and outside training)
  alive: {weight: 5.0}                       # survival bonus (as football: standing must pay)
  lin_vel_z: {weight: -0.5}
  ang_vel_xy: {weight: -0.05}
  flat_orientation: {weight: -2.0}
  joint_torques: {weight: -1.5e-7}
  joint_acc: {weight: -2.5e-7}
  action_rate: {weight: -0.01}
  joint_pos_limits: {weight: -1.0}
  upper_body_deviation: {weight: -0.1}
  termination: {weight: -200.0}
