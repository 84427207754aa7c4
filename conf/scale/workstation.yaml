# @package _global_
# A CPU workstation budget that learns (issue 16): 256 envs x 24 steps x 3000 iterations = 18.4 M frames,
# about 2 h 20 min on the 2-core reference machine (bf16, ~2.8 s per iteration); the networks, the action scale
# (0.25), the PPO epochs / minibatches / clip / GAE and the evaluation (20 s episodes, velocity commands, pushes)
# are the paper's. What differs from scale=paper, each from the single-seed probes of issue 16:
# - a fixed learning rate 3e-4 for the first 800 iterations instead of RSL-RL's adaptive rule from the start: with
#   256 envs the rule drops the rate to its 1e-5 floor in iteration 1 and never climbs back (probe: episode length
#   173 vs 89 steps at iteration 120); started at iteration 300 it settles at ~3e-5, 10x below the fixed rate (the
#   KL stays ~0.02 even there; a probe of 2026-12-15, stopped). From iteration 800 the rule acts with a floor of 1e-4: the KL
#   per update falls from ~0.15 to ~0.04 and the run reached 82.6 % evaluated survival at 1701 iterations, where
#   the fixed-lr run had 61.6 % at 1209 (one seed each; docs/walking.md);
# - an initial action std of 0.5 instead of 1.0 (1.0 x 0.25 rad makes the feet hop; most early episodes end
#   within a second);
# - pushes ramped in over iterations 100-300 (off before), so that standing is learned before recovery.
# Walking only (conf/scale_task/workstation_locomotion.yaml): linear-velocity tracking weighted 2.0 (mjlab's G1
# value) instead of 1.0: imu_pe evaluated 97.9 % / 0.208 m/s at 1701 iterations against 82.6 % / 0.532.
env:
  num_envs: 256
train:
  iterations: 3000
  checkpoint_every: 50
algo:
  schedule: adaptive
  adaptive_from: 800
  min_lr: 1.0e-4
  lr: 3.0e-4
  init_noise_std: 0.5
curriculum:
  push_ramp_iterations: [100, 300]
eval:
  episodes: 4096
  max_envs: 1024
