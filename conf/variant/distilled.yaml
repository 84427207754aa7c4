# Distilled (object tasks): a blind student with Blind-SE's input, trained by DAgger from the privileged teacher.
name: distilled
label: "Distilled"
policy_terms: [projected_gravity, ang_vel, q_rel, qd, last_action]
history: 5
se_feedback: false
learner: dagger
teacher_variant: privileged
