"""blinddex's Hydra plugins (the Slurm launcher)."""
