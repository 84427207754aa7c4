# Blind+VS+SE (suitcase): variable stiffness and the estimate fed back.
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: blind_vs_se
label: "Blind+VS+SE"
policy_terms: [projected_gravity, ang_vel, q_rel, qd, last_action]
history: 5
se_feedback: true
variable_stiffness: true
learner: ppo
