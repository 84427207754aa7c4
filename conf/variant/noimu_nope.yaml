# -IMU-PE: joint encoders only (no IMU, no previous action).
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: noimu_nope
label: "-IMU-PE"
policy_terms: [command, q_rel, qd]
history: 1
se_feedback: false   # +SE: append the estimator's previous estimate to the actor's input (object tasks' blind_se)
learner: ppo
