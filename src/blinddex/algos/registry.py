"""The learners a variant can name (`variant.learner`)."""

from __future__ import annotations

from blinddex.algos.dagger import DAgger
from blinddex.algos.learner import Learner
from blinddex.algos.ppo import PPO
from blinddex.errors import ConfigError

LEARNERS: dict[str, type[Learner]] = {cls.name: cls for cls in (PPO, DAgger)}


def get_learner(name: str) -> type[Learner]:
    """The learner class a variant names; an unknown name lists the valid ones."""
    if name not in LEARNERS:
        raise ConfigError(f"unknown learner {name!r} (variant.learner); valid learners: {', '.join(LEARNERS)}")
    return LEARNERS[name]
