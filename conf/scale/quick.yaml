# @package _global_
# CPU-sized smoke of the full pipeline on a 2-core machine: ~8 minutes of training with the paper's
# networks and PPO settings; far from convergence (the paper trains 5000 iterations x 4096 envs).
env:
  num_envs: 256
train:
  iterations: 80
  checkpoint_every: 20
eval:
  episodes: 128
