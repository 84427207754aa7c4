# Blind-SE (object tasks): proprioception only, RL from scratch; the estimator is purely diagnostic.
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: blind_nose
label: "Blind-SE"
policy_terms: [projected_gravity, ang_vel, q_rel, qd, last_action]
history: 5
se_feedback: false
learner: ppo
