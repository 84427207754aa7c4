# +IMU+PE: IMU (projected gravity, angular velocity) and the previous action a_{t-1}.
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: imu_pe
label: "+IMU+PE"
policy_terms: [projected_gravity, ang_vel, command, q_rel, qd, last_action]
history: 1        # paper: K = 1 for locomotion
se_feedback: false   # +SE: append the estimator's previous estimate to the actor's input (object tasks' blind_se)
learner: ppo
