"""The checkpoint record: one typed description of `checkpoint.pt`, written and read only here.

Training writes it, resume reads it back, evaluation and the teacher lookup (DAgger, kickstarting) restore the actor and the
estimator from it (and export will). A missing, corrupt, foreign or old-format file is a CheckpointError naming it.
"""

from __future__ import annotations

import io
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

import torch

from blinddex.algos.estimator import Estimator
from blinddex.algos.ppo import make_networks
from blinddex.errors import CheckpointError
from blinddex.runs import atomic_write_bytes

CHECKPOINT_FORMAT = "blinddex-checkpoint-2"


@dataclass
class Checkpoint:
    """Everything one run keeps between iterations (and everything evaluation needs)."""

    iteration: int  # iterations completed
    frames: int  # environment steps collected so far
    task: str
    variant: str
    robot: str
    learner: str  # the Learner's name (ppo, dagger)
    dims: dict[str, int]  # sizes of policy, critic, action and estimator_target
    policy_layout: dict[str, list[int]]  # term -> [start, stop) of the newest frame in `policy`
    learner_state: dict[str, Any]  # the learner's state_dict (networks, optimizer, its random state)
    estimator_state: dict[str, Any]  # the estimator learner's state_dict
    rng: dict[str, torch.Tensor]  # torch (global), env (its generator), update (minibatch permutations)
    teacher: str | None = None  # DAgger, kickstarting: the teacher checkpoint it learned from
    extra: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ files
    def save(self, path: Path) -> None:
        """torch.save the record (with its format tag) atomically: readers never see a partial file."""
        buf = io.BytesIO()
        torch.save({"format": CHECKPOINT_FORMAT, **asdict(self)}, buf)
        atomic_write_bytes(Path(path), buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> "Checkpoint":
        path = Path(path)
        if not path.is_file():
            raise CheckpointError(f"checkpoint not found: {path}")
        try:
            state = torch.load(path, map_location="cpu", weights_only=False)
        except Exception as exc:  # torch raises several types for truncated / garbage files
            raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({type(exc).__name__}: {exc})") from None
        if not isinstance(state, dict) or not str(state.get("format", "")).startswith("blinddex-checkpoint"):
            raise CheckpointError(f"checkpoint {path} is not a blinddex checkpoint (format {CHECKPOINT_FORMAT})")
        if state["format"] != CHECKPOINT_FORMAT:
            raise CheckpointError(f"checkpoint {path} has format {state['format']}, this blinddex reads "
                                  f"{CHECKPOINT_FORMAT}; retrain it (force=true moves the old run aside)")
        state.pop("format")
        try:
            return cls(**state)
        except TypeError as exc:
            raise CheckpointError(f"checkpoint {path} is incomplete ({exc})") from None

    # ------------------------------------------------------------------ checks and restoring
    def check_run(self, task: str, variant: str, path: Path | str) -> None:
        """The checkpoint belongs to a run of `task` / `variant`."""
        if (self.task, self.variant) != (task, variant):
            raise CheckpointError(f"checkpoint {path} was trained on {self.task}/{self.variant}, not {task}/{variant}")

    def actor_state(self) -> dict[str, Any]:
        return self.learner_state["actor"]

    def networks(self, algo_cfg: Mapping[str, Any], critic: bool = False):
        """The actor-critic networks of the configured shapes with the saved actor (and critic) loaded, eval mode."""
        d = self.dims
        nets = make_networks(d["policy"], d["critic"], d["action"], algo_cfg)
        try:
            nets.actor.load_state_dict(self.actor_state())
            if critic:
                nets.critic.load_state_dict(self.learner_state["critic"])
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(f"checkpoint does not fit the configured networks: {exc}") from None
        nets.actor.eval()
        return nets

    def estimator(self, estimator_cfg: Mapping[str, Any]):
        """The saved state estimator (eval mode)."""
        est = Estimator(self.dims["policy"], self.dims["estimator_target"], list(estimator_cfg["hidden"]),
                        float(estimator_cfg["input_eps"]), float(estimator_cfg["target_eps"]))
        try:
            est.load_state_dict(self.estimator_state["estimator"])
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(f"checkpoint's estimator does not fit the configuration: {exc}") from None
        return est.eval()


def layout_record(layout: Mapping[str, slice]) -> dict[str, list[int]]:
    """A group layout as saved in checkpoints: term -> [start, stop)."""
    return {k: [s.start, s.stop] for k, s in layout.items()}
