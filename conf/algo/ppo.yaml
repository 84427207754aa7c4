# PPO with the paper's hyper-parameters (Methods) and RSL-RL semantics (src/blinddex/algos/ppo.py says
# what is TorchRL's and what is added).
defaults:
  - /schema/algo/ppo@_here_
  - _self_
name: ppo
steps_per_env: 24        # rollout length per environment and iteration
num_epochs: 5
num_minibatches: 4
gamma: 0.99
lam: 0.95                # GAE lambda
clip: 0.2                # surrogate clip; the value loss is clipped with the same 0.2
entropy_coef: 0.001
value_coef: 1.0
max_grad_norm: 1.0
lr: 3.0e-4               # initial learning rate
schedule: adaptive       # adaptive: RSL-RL KL rule (x/÷ 1.5 outside [kl/2, 2 kl], lr in [1e-5, 1e-2]); fixed
desired_kl: 0.015
adaptive_from: 1         # iteration from which the KL rule acts (before it the lr stays at `lr`); 1 = the paper
min_lr: 1.0e-5           # the KL rule's floor (RSL-RL's)
init_noise_std: 1.0      # learned state-independent action std: a number, or per body group / joint, e.g.
                         # {legs: 0.5, waist: 0.3, arms: 1.0} (groups legs, waist, arms, or regular expressions
                         # over the joint names, first match wins; every joint must match; +VS gain logits
                         # take their joint's std)
init_action_mean: null   # the fresh actor's mean action per joint, in action units (q_des offset / robot.action_scale):
                         # {body group, joint name or regex: value}, first match wins, other joints as initialized
                         # (e.g. {right_hip_pitch_joint: -4.28}: the hip flexed 1.07 rad); null = off
kickstart: null          # {coef: c, ramp_iterations: [start, full]}: each minibatch's loss also has
                         # c * mean |mu - mu_teacher|^2 (summed over the action dims), the actor's mean action
                         # against a frozen teacher's (`teacher`: a PPO or DAgger run without +SE; null = this
                         # task and seed's privileged run) on the teacher's own input; c before `start`, fading
                         # linearly to 0 at `full`; off during the critic warm-up; null = off (the paper)
critic_warmup_iterations: 0  # iterations 1..N update only the critic and the estimator: the actor, its std and
                         # its input normalizer stay exactly as they were (e.g. after a warm start); 0 = off
actor_hidden: [1024, 512, 256]   # ELU
critic_hidden: [1024, 512, 256]  # ELU; the critic reads the `critic` group (asymmetric actor-critic)
normalizer_eps: 1.0e-2   # empirical normalization: (x - mean) / (std + eps)
