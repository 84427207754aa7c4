# Football trapping (paper: "Active Football Localization and Trapping"): find a randomly placed ball by touch
# and trap it under the right foot. The paper does not publish its weights or thresholds; the values below are
# this project's, chosen as documented. Rewards are summed as weight * term * dt (dt = 0.02 s): weights are
# "per second".
defaults:
  - /schema/task/football@_here_
  - _self_
name: football
episode_s: 6.0             # paper: 6 s episodes (300 control steps)
train_episode_s: null      # training episodes' time-out (s) when set; null = episode_s (evaluation and
                           # rendering always run episode_s)
iterations: 5000           # paper: football policies train for 5000 PPO iterations
soft_joint_limit: 0.9      # joint_pos_limits penalizes leaving the central 90 % of each joint's range
success_contact_s: 1.0     # paper: success = total right-foot-ball contact time > 1 s within the episode

kick_foot: right_ankle_roll_link     # the foot that traps the ball
support_foot: left_ankle_roll_link   # the foot that must stay planted
torso_body: torso_link               # the frame of the ball's position (estimator target, privileged state)
sole_offset: [0.04, 0.0, -0.034]     # centre of the sole in the ankle-roll link's frame (from the foot capsules)

ball:                      # FIFA size 5 (r 0.11 m, 410-450 g), one per environment, resampled at every reset
  radius: 0.11             # m
  mass: [0.41, 0.45]       # kg, uniform; inertia follows as a thin shell, 2/3 m r^2
  friction: [0.5, 0.8]     # sliding friction, uniform (public football configs use 0.5-0.8)
  torsional_friction: 0.005  # m
  rolling_friction: [0.001, 0.005]  # m (rolling-resistance torque / normal force): a hard floor to short grass;
                                    # a ball rolling at 1 m/s stops after ~1-4 s
  # Bounciness: MuJoCo's soft contact with solref = (timeconst, dampratio); dampratio < 1 bounces. Measured in
  # drops from 0.4-1 m at dt 0.005 (tests/test_football.py::test_ball_bounces): restitution ~0.3-0.55 over this
  # range, the 0.35-0.5 of public configs. The ball has contact priority, so these govern its foot contacts too.
  solref_timeconst: 0.03   # s (>= 2 dt for a stable contact)
  dampratio: [0.25, 0.4]   # uniform
  # Spawn rectangle, 0.3 m (forward) x 0.4 m (sideways), in the robot's starting frame (origin below the
  # pelvis, x forward, y left; the robot always starts facing +x). The right foot stands at y = -0.12 with its
  # toe at x = 0.14; the bent knees put the shins further forward at the ball's height. The rectangle is centred
  # on the right foot's line; its near edge is 1 cm beyond the closest ball position that touches a shin under
  # the reset's joint noise (x = 0.24; measured), so a ball never starts touching the robot.
  spawn:
    x: [0.27, 0.57]        # m ahead of the pelvis: 0.13-0.43 m ahead of the right toe
    y: [-0.32, 0.08]       # m: from 0.20 m right of the right foot to 0.20 m left of it (in front of the left foot)
    # Training curriculum (conf/train.yaml `curriculum.spawn_ramp_iterations`, null = off): before `start` every
    # ball is placed at `first`, the rectangle's nearest point on the right foot's line (0.13 m ahead of the toe);
    # the rectangle then grows around it, linearly, to the full one at `full`. Evaluation always uses the full one.
    first: [0.27, -0.12]
    ramp_iterations: ${curriculum.spawn_ramp_iterations}
  # Reverse curriculum (conf/train.yaml `curriculum.start_on_object`, null = off): a share of the training resets
  # starts with the right leg raised in a pose drawn from these offsets to q_default (rad; the ankle pitch takes
  # -(hip_pitch + knee): the sole level in pitch, within the hip roll's tilt; those four joints without the reset's
  # joint noise; every range is checked to keep the ankle within its limits) and the ball at rest right under the
  # sole centre (or beside it: ball_offset), which then hovers 1-8 cm above the ball's top (0.22 m), 0.33-0.53 m ahead of the pelvis (inside
  # the spawn rectangle's x range). The PD targets hold that whole start pose until the policy's first action.
  on_foot:
    hip_pitch: [-1.12, -1.02]
    knee: [0.25, 0.8]
    hip_roll: [-0.1, 0.1]
    ball_offset: 0.0       # m: the ball instead up to this far from under the sole (uniform over the disc, then
                           # clamped into the spawn rectangle, so a large d piles balls on its edges; at 0.15 no
                           # start touches the robot, tested): the raised foot must find it; 0 = right under it
  start_on_foot: ${curriculum.start_on_object}   # {share, ramp_iterations} or null (training only)
  # Slow ball (conf/train.yaml `curriculum.object_damping`, null = off): during training the ball's translational
  # dofs get a damping D (N s/m) at each reset, from start_value falling linearly to 0 over the ramp; evaluation
  # and rendering always play the real ball (D = 0).
  slow_ball: ${curriculum.object_damping}   # {start_value, ramp_iterations} or null (training only)
  slow_ball_gate: null     # m, with the slow ball: damp the ball only while the right sole's centre is this far over
                           # its centre and within a radius of it horizontally (a sole on its top; a flat trap: 0.11),
                           # the real ball otherwise: a side-press no longer holds it; null = damped at every step

# Balance assist (conf/train.yaml `curriculum.balance_assist`, null = off): during training a harness, a torque on
# the pelvis toward upright and an upward force below standing height, fading to 0 over its ramp
# (src/blinddex/envs/assist.py); evaluation and rendering never.
balance_assist: ${curriculum.balance_assist}   # {tilt_stiffness, height_stiffness, ramp_iterations} or null

init:                      # the robot starts standing in the default pose
  joint_pos_noise: 0.05    # rad, uniform around q_default
  base_vel_noise: 0.05     # m/s and rad/s, uniform, all 6 base velocity components

soft_terminations: ${curriculum.soft_terminations}   # training only: terminations as penalties or with
                           # ramped thresholds (conf/train.yaml); null = every termination in full
terminations:              # each ends an episode as a failure, reported per episode as ended_by/<name>
  fall: {max_tilt_deg: 45.0, min_base_height: 0.5}  # pelvis tilt from upright (deg), pelvis height (m; standing 0.76)
  illegal_ball_contact: {}   # any robot part but the right foot touching the ball
  illegal_ground_contact: {} # any robot part but the feet touching the floor
  ball_displacement: {max_distance: 0.5}   # m: ball centre (horizontal) from where it was placed (kicked away)
  ball_force: {max_force: 250.0}           # N: right-foot-ball net contact force (standing on it: body weight 327 N)
  support_foot_motion: {max_distance: 0.15}  # m: left foot (horizontal) from where it started (no walking away)

noise:                     # uniform observation noise on the actor's input (half-width, term units)
  projected_gravity: 0.05
  ang_vel: 0.2
  q_rel: 0.01
  qd: 1.5

domain_randomization:      # robot and floor, resampled per environment at every reset (the ball: see `ball`)
  mass_scale: [0.9, 1.1]   # every robot link's mass times U[0.9, 1.1]
  friction: [0.4, 1.2]     # sliding friction of the robot's geoms and the floor
  motor_strength: [0.9, 1.1]  # Kp and Kd of each actuator times U[0.9, 1.1]

rewards:
  foot_above_ball: {weight: 5.0, std: 0.2}   # the dominant terms: the right sole over the ball (a kernel wide
  foot_ball_contact: {weight: 10.0, min_sole_height: null}  # enough to be felt from the rectangle's far corner)
                            # and touching it; min_sole_height h (m): only a touch from above pays, the sole
                            # centre >= h over the ball centre (a trap's sole is 0.11 over it); null = any touch
  foot_ball_approach: null  # shaping, off: the change of a distance kernel of the sole-ball distance per second
                            # (potential-based: standing near the ball pays nothing), e.g. {weight: 10.0, std: 0.3}
  foot_lift_near_ball: null  # shaping toward a trap, off: the sole's height (a fraction of `height`, m) times a
                             # gaussian of its horizontal distance to the ball, e.g. {weight: 2.0, std: 0.2, height: 0.22}
  joint_pose: null          # pose prior, off: exp(-sum (q - q_default - offset)^2 / std^2) over the named joints,
                            # e.g. {weight: 5.0, std: 1.0, pose: {right_knee_joint: 0.5}, fade_iterations: [250, 500]}
                            # (fade_iterations: full weight before start, 0 from full on and outside training)
  # Survival bonus. Without it the per-step balance and smoothness penalties (~ -0.09 per step under the initial
  # exploration noise) make an early fall (-4) cheaper than a 6 s episode: in a quick-scale privileged run the
  # episode length fell from 38 to 30 steps over 34 iterations. With +0.1 per step, standing pays.
  alive: {weight: 5.0}
  support_foot_motion: {weight: -1.0}        # (m/s)^2 of the left foot: keep it planted
  lin_vel_z: {weight: -0.5}                  # balance
  ang_vel_xy: {weight: -0.05}
  flat_orientation: {weight: -2.0}
  joint_torques: {weight: -1.5e-7}           # smooth motion
  joint_acc: {weight: -2.5e-7}
  action_rate: {weight: -0.01}
  joint_pos_limits: {weight: -1.0}
  upper_body_deviation: {weight: -0.1}
  termination: {weight: -200.0}              # x dt = -4 per failure
