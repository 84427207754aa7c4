# Weights & Biases, offline: files under <run dir>/wandb, upload later with `wandb sync <run dir>/wandb/offline-run-*`.
defaults:
  - /schema/logger/logger@_here_
  - _self_
name: wandb
mode: offline
project: blinddex
entity: null
