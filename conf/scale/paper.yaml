# @package _global_
# The paper's scale: 4096 environments, the task's iteration count (5000 for walking), 4096 eval episodes.
env:
  num_envs: 4096
train:
  iterations: ${task.iterations}
eval:
  episodes: 4096
