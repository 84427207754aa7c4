# Blind+SE (object tasks): as Blind-SE, plus the estimator's previous estimate z_hat(t-1) in the input.
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: blind_se
label: "Blind+SE"
policy_terms: [projected_gravity, ang_vel, q_rel, qd, last_action]
history: 5
se_feedback: true
learner: ppo
