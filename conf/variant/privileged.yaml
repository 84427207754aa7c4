# Privileged (object tasks): the actor also reads the true object state (task-defined, torso frame).
# A diagnostic baseline trained with the same PPO recipe; also the teacher of `distilled`.
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: privileged
label: "Privileged"
policy_terms: [projected_gravity, ang_vel, q_rel, qd, last_action, object_state]
history: 5            # paper: K = 5 (0.1 s) for the object-interaction policies
se_feedback: false
learner: ppo
