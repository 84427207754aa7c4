# @package _global_
# The tiniest run that exercises every code path (tests): 2 iterations of 8 envs, small networks, 2 s episodes,
# one MuJoCo thread and one torch thread (8 envs and 32-unit layers gain nothing from more; the test suite runs
# many of these one after another).
env:
  num_envs: 8
  nthread: 1
train:
  iterations: 2
  checkpoint_every: 1
  torch_threads: 1
algo:
  steps_per_env: 8
  actor_hidden: [32, 32]
  critic_hidden: [32, 32]
estimator:
  hidden: [32, 32]
task:
  episode_s: 2.0
eval:
  episodes: 8
