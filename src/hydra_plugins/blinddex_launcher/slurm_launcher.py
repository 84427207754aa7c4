"""Hydra discovers launchers only inside the `hydra_plugins` package: this is blinddex's Slurm launcher there
(everything it does is in `blinddex.slurm`)."""

from blinddex.slurm import SlurmLauncher


class BlindDexSlurmLauncher(SlurmLauncher):
    """`hydra/launcher=slurm`: see `blinddex.slurm`."""
