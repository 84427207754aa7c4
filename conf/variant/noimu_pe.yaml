# -IMU+PE: joint encoders and the previous action only (no IMU).
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: noimu_pe
label: "-IMU+PE"
policy_terms: [command, q_rel, qd, last_action]
history: 1
se_feedback: false   # +SE: append the estimator's previous estimate to the actor's input (object tasks' blind_se)
learner: ppo
