# The paper's football table: 4 variants x 5 seeds at paper scale. The distilled students need their privileged
# teachers (same seed, same runs root), so they run in a second stage, once the first has finished.
#   python -m blinddex.sweep sweeps/football.yaml [--dry-run] [hydra/launcher=slurm ...]
table: football
task: football
seeds: 0-4
stages:
  - variants: [privileged, blind_nose, blind_se]
  - variants: [distilled]
overrides: [scale=paper]
