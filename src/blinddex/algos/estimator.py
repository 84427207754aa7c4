"""The proprioceptive state estimator: a separate network that decodes task state from the policy's input.

Paper (Proprioceptive State Estimation): an MLP [256, 256, 256, 128] ELU reads exactly the actor's input
history; inputs and targets are standardized per dimension; an L2 loss on the standardized targets; its own
Adam optimizer whose learning rate is set to PPO's current adaptive rate at every update; trained on the same
collected batches as PPO; no gradient ever reaches the policy (the input is detached, the parameters are
disjoint).
"""

from __future__ import annotations

from typing import Any, Mapping

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import LossModule

from blinddex.algos.minibatch import minibatches
from blinddex.algos.normalizer import EmpiricalNormalization
from blinddex.algos.ppo import mlp


class Estimator(nn.Module):
    """z_hat = destandardize(MLP(normalize(policy input))); `forward` returns the standardized prediction."""

    def __init__(self, in_dim: int, target_dim: int, hidden: list[int], input_eps: float = 1e-2,
                 target_eps: float = 1e-4):
        super().__init__()
        self.input_norm = EmpiricalNormalization(in_dim, eps=input_eps)
        self.target_norm = EmpiricalNormalization(target_dim, eps=target_eps)
        self.net = mlp(in_dim, target_dim, hidden)

    def forward(self, policy: torch.Tensor) -> torch.Tensor:
        return self.net(self.input_norm(policy.detach()))

    def standardize(self, target: torch.Tensor) -> torch.Tensor:
        return self.target_norm(target)

    def estimate(self, policy: torch.Tensor) -> torch.Tensor:
        """The estimate in the target's own units."""
        tn = self.target_norm
        return self.forward(policy) * (tn.std + tn.eps) + tn.mean


class EstimatorLoss(LossModule):
    """Mean squared error between the standardized prediction and the standardized target."""

    def __init__(self, estimator: Estimator, in_key: str = "policy", target_key: str = "estimator_target"):
        super().__init__()
        self.estimator = estimator
        self.in_key, self.target_key = in_key, target_key

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        pred = self.estimator(tensordict.get(self.in_key))
        target = self.estimator.standardize(tensordict.get(self.target_key))
        loss = (pred - target).pow(2).mean()
        return TensorDict({"loss_estimator": loss}, batch_size=[])


class EstimatorLearner:
    """Trains the estimator on each collected batch with PPO's epochs x minibatches and PPO's current lr."""

    def __init__(self, policy_dim: int, target_dim: int, cfg: Mapping[str, Any], ppo_cfg: Mapping[str, Any],
                 groups: Mapping[str, slice | tuple[slice, float]] | None = None, device: torch.device | str = "cpu"):
        self.estimator = Estimator(policy_dim, target_dim, list(cfg["hidden"]), float(cfg["input_eps"]),
                                   float(cfg["target_eps"])).to(device)
        self.loss = EstimatorLoss(self.estimator)
        self.optimizer = torch.optim.Adam(self.estimator.net.parameters(), lr=float(ppo_cfg["lr"]))
        self.epochs, self.minibatches = int(ppo_cfg["num_epochs"]), int(ppo_cfg["num_minibatches"])
        self.max_grad_norm = float(ppo_cfg["max_grad_norm"])
        # error groups: name -> (slice of the target, unit scale); `rmse_<name>` is reported in those units
        self.groups = {k: v if isinstance(v, tuple) else (v, 1.0) for k, v in (groups or {}).items()}
        self.module = TensorDictModule(self.estimator.estimate, in_keys=["policy"], out_keys=["estimate"])

    @property
    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])

    def update(self, batch: TensorDictBase, lr: float, generator: torch.Generator | None = None) -> dict[str, float]:
        """Set the lr to PPO's, train on the batch, then let the normalizers absorb it (as PPO does)."""
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        flat = batch.select("policy", "estimator_target").reshape(-1)
        with torch.no_grad():  # the error before this update: an honest held-out measure for this batch
            pre = self.errors(flat)
        total = 0.0
        for mb in minibatches(flat, self.epochs, self.minibatches, generator):
            loss = self.loss(mb)["loss_estimator"]
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.estimator.net.parameters(), self.max_grad_norm)
            self.optimizer.step()
            total += float(loss.detach())
        self.estimator.input_norm.update(flat.get("policy"))
        self.estimator.target_norm.update(flat.get("estimator_target"))
        return {"estimator/loss": total / (self.epochs * self.minibatches), "estimator/lr": self.lr,
                **{f"estimator/{k}": v for k, v in pre.items()}}

    @torch.no_grad()
    def errors(self, td: TensorDictBase) -> dict[str, float]:
        """`err`: MSE over standardized target dimensions; `rmse_<group>`: RMS of the group's Euclidean error,
        in the group's units."""
        policy, target = td.get("policy"), td.get("estimator_target")
        out = {"err": float((self.estimator(policy) - self.estimator.standardize(target)).pow(2).mean())}
        est = self.estimator.estimate(policy)
        for name, (sl, scale) in self.groups.items():
            out[f"rmse_{name}"] = scale * float((est[..., sl] - target[..., sl]).pow(2).sum(-1).mean().sqrt())
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"estimator": self.estimator.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.estimator.load_state_dict(state["estimator"])
        self.optimizer.load_state_dict(state["optimizer"])
