# Weights & Biases, online (needs `wandb login` and network).
name: wandb
mode: online
project: blinddex
entity: null
