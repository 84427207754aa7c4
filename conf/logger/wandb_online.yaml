# Weights & Biases, online (needs `wandb login` and network).
defaults:
  - /schema/logger/logger@_here_
  - _self_
name: wandb
mode: online
project: blinddex
entity: null
