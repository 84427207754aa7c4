# The paper's suitcase table: 6 variants x 5 seeds at paper scale (6000 iterations; the task sets them).
table: suitcase
task: suitcase
seeds: 0-4
stages:
  - variants: [privileged, blind_nose, blind_se, blind_vs_nose, blind_vs_se]
  - variants: [distilled]
overrides: [scale=paper]
