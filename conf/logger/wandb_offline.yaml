# Weights & Biases, offline: files under <run dir>/wandb, upload later with `wandb sync <run dir>/wandb/offline-run-*`.
name: wandb
mode: offline
project: blinddex
entity: null
