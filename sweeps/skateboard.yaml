# The paper's skateboard table: 4 variants x 5 seeds at paper scale (8000 iterations; the task sets them).
table: skateboard
task: skateboard
seeds: 0-4
stages:
  - variants: [privileged, blind_nose, blind_se]
  - variants: [distilled]
overrides: [scale=paper]
