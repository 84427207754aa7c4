# Distilled (object tasks): a blind student with Blind-SE's input, trained by DAgger from the privileged teacher
# (paper: "a common practice to confront partial observability"). See src/blinddex/algos/dagger.py.
defaults:
  - /schema/variant/variant@_here_
  - _self_
name: distilled
label: "Distilled"
policy_terms: [projected_gravity, ang_vel, q_rel, qd, last_action]
history: 5
se_feedback: false
learner: dagger
teacher_variant: privileged   # default teacher: <runs_root>/<task>/privileged/seed<seed>; or teacher=<dir|ckpt>
dagger:
  lr: 5.0e-4                  # Adam, constant (there is no KL to adapt to); the estimator trains at this lr too
  num_epochs: 5               # passes over each collected batch (PPO's 5 x 4 minibatches)
  num_minibatches: 4
  max_grad_norm: 1.0
  # beta: probability that the teacher's action is executed (per env and step), decaying linearly to 0 over
  # the first beta_decay_iterations; beta_start 0 (or 0 iterations) is pure on-policy DAgger. While beta > 0
  # the executed (teacher's) action returns as the student's `last_action` input and carries object
  # information the student will not have alone (its estimator reads ~5 cm in training, ~18 cm in evaluation
  # in a quick football run).
  beta_start: 1.0
  beta_decay_iterations: 50
