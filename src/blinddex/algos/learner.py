"""The learner interface the runner drives: PPO and DAgger implement it, so the training loop has no branches.

Per iteration the runner collects a batch with `collect_policy`, calls `update(batch)`, then
`begin_iteration(it + 1)` before the next batch is collected. `state_dict` is what a checkpoint keeps of the
learner (networks, optimizer, its own random state); `actor_state()` is the part evaluation and export need.
"""

from __future__ import annotations

from typing import Any, ClassVar, Mapping

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class Learner:
    """Base class: a learner built from a composed config, the env and the actor-critic networks."""

    name: ClassVar[str]
    # progress-line label -> metrics key of this learner's own statistics
    progress_keys: ClassVar[Mapping[str, str]] = {}

    @classmethod
    def prepare(cls, cfg: Mapping[str, Any]) -> Any:
        """Checks and inputs that must be ready before anything is written (DAgger, kickstarting: the teacher)."""
        return None

    @classmethod
    def teacher_variant(cls, prepared: Any) -> Mapping[str, Any] | None:
        """The variant whose actor input the env must also emit as `teacher_policy` (DAgger, kickstarting), or None."""
        return None

    @classmethod
    def build(cls, cfg: Mapping[str, Any], env, nets, prepared: Any, iterations: int, seed: int) -> "Learner":
        raise NotImplementedError

    collect_policy: TensorDictModuleBase  # what the collector runs (the +SE estimator is appended by the runner)
    teacher_path: str | None = None  # the teacher checkpoint a learner learns from (recorded in checkpoints)

    @property
    def lr(self) -> float:
        """The current learning rate (the estimator trains at it)."""
        raise NotImplementedError

    def fork_lr(self, before: Mapping[str, Any], after: Mapping[str, Any], iteration: int) -> str | None:
        """A fork (`fork_from`) loaded a checkpoint trained under config `before` and goes on under `after` from
        `iteration`: set the rate `after` asks for where the loaded optimizer's would differ from it, and say
        what changed (None: nothing)."""
        return None

    def _set_lr(self, lr: float, why: str) -> str:
        """Every parameter group of `self.optimizer` at `lr`; the line `fork_lr` says."""
        loaded = self.lr
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        return f"lr {loaded:g} -> {lr:g} ({why})"

    def begin_iteration(self, iteration: int) -> None:
        """Called before the batch of `iteration` (1-based) is collected."""

    def update(self, batch: TensorDictBase, generator: torch.Generator | None = None) -> dict[str, float]:
        raise NotImplementedError

    def actor_state(self) -> dict[str, Any]:
        """The actor's state dict (what evaluation, a DAgger teacher and export load)."""
        raise NotImplementedError

    def state_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        raise NotImplementedError
