# Blind+VS-SE (suitcase): Blind-SE with variable stiffness, extra outputs alpha = sigmoid(a_alpha) per joint
# scaling the whole PD torque (paper: Variable Stiffness Control).
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: blind_vs_nose
label: "Blind+VS-SE"
policy_terms: [projected_gravity, ang_vel, q_rel, qd, last_action]
history: 5
se_feedback: false
variable_stiffness: true
learner: ppo
