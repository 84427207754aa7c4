# The paper's walking table (observation ablations): 3 variants x 5 seeds at paper scale.
#   python -m blinddex.sweep sweeps/walking.yaml [--dry-run] [hydra/launcher=slurm ...]
table: locomotion
task: locomotion
seeds: 0-4
stages:
  - variants: [imu_pe, noimu_pe, noimu_nope]
overrides: [scale=paper]
