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
# The actor's first mean gain logit (its output bias; the paper's alpha = sigmoid(a) is unchanged). At 0 every
# joint starts at half stiffness and the G1 sags and falls within 0.2 s (smoke runs: 10-step episodes); at 2
# alpha starts at 0.88.
stiffness_logit_init: 2.0
# The logits are part of the action: last_action feeds all 58 outputs back, and action_rate penalizes changes of
# the logits as of the targets.
learner: ppo
