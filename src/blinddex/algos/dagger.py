"""DAgger: a blind student imitates a privileged teacher on the states the student itself visits.

Paper ("Distilled"): the student has Blind-SE's input (proprioception, K = 5) and the actor MLP of every
policy; the teacher is a finished `privileged` PPO run. Per iteration:

1. collect a batch with the *mixture* policy: in each environment and step the teacher's deterministic action
   is executed with probability beta, the student's deterministic action otherwise (beta decays linearly from
   `beta_start` to 0 over `beta_decay_iterations`; 0 from the start is pure on-policy DAgger);
2. every visited state is labelled with the teacher's deterministic action;
3. the student regresses the labels with TorchRL's `BCLoss` (MSE) and Adam, for `num_epochs` x
   `num_minibatches` steps on that batch (online DAgger: the latest batch only, no aggregation buffer);
4. the student's input normalizer then absorbs the batch (the same timing as PPO's).

The teacher's parameters and normalizer are frozen (requires_grad False, never updated).
"""

from __future__ import annotations

from typing import Any, Mapping

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import BCLoss

from blinddex.algos.learner import Learner
from blinddex.algos.minibatch import minibatches
from blinddex.algos.ppo import Networks
from blinddex.algos.teacher import frozen, load_teacher, mean_action_module, mean_network, restore_teacher


class MixturePolicy(nn.Module):
    """Acts with the teacher with probability `beta` (per env and step), else with the student; always writes
    the teacher's action as `teacher_action` (the label) and the student's as `student_action`."""

    def __init__(self, student: nn.Module, teacher: nn.Module, generator: torch.Generator):
        super().__init__()
        self.student, self.teacher = student, teacher
        self.generator = generator
        self.beta = 0.0

    def forward(self, policy: torch.Tensor, teacher_policy: torch.Tensor):
        with torch.no_grad():
            teacher = self.teacher(teacher_policy)
            student = self.student(policy)
            if self.beta > 0.0:
                # drawn on the CPU generator (saved in checkpoints), whatever device the networks are on
                use_teacher = (torch.rand(policy.shape[0], 1, generator=self.generator) < self.beta).to(policy.device)
                action = torch.where(use_teacher, teacher, student)
            else:
                action = student
        return action, teacher, student


class DAgger(Learner):
    """The student's supervised update on one collected batch (see the module docstring)."""

    name = "dagger"
    progress_keys = {"imitation": "dagger/action_err", "beta": "dagger/beta", "lr": "lr"}

    @classmethod
    def prepare(cls, cfg):
        return load_teacher(cfg)  # fails before anything is written when there is no usable teacher

    @classmethod
    def teacher_variant(cls, prepared):
        return prepared[0]["variant"]

    @classmethod
    def build(cls, cfg, env, nets, prepared, iterations: int, seed: int) -> "DAgger":
        """The learner for a distilled run: the teacher's actor restored from its checkpoint, checked against the
        environment's `teacher_policy` layout."""
        teacher = restore_teacher(prepared, env, next(nets.actor.parameters()).device)
        learner = cls(nets, teacher, cfg["variant"]["dagger"], iterations, torch.Generator().manual_seed(seed + 2))
        learner.teacher_path = str(prepared[2].resolve())
        return learner

    def __init__(self, student: Networks, teacher: Networks, cfg: Mapping[str, Any], iterations: int,
                 generator: torch.Generator | None = None):
        self.student, self.cfg = student, cfg
        self.iterations = iterations
        self.teacher = teacher
        for net in (teacher.actor, teacher.critic):
            frozen(net)
        student_mean, teacher_mean = mean_network(student), mean_network(teacher)
        self.policy = TensorDictModule(
            MixturePolicy(student_mean, teacher_mean, generator or torch.Generator().manual_seed(0)),
            in_keys=["policy", "teacher_policy"], out_keys=["action", "teacher_action", "student_action"],
        )
        # BCLoss reads the label at its action key and the student writes its prediction there
        self.loss = BCLoss(mean_action_module(student, "policy", "action"), loss_function="l2")
        self.params = [p for p in student_mean.parameters() if p.requires_grad]
        self.optimizer = torch.optim.Adam(self.params, lr=float(cfg["lr"]))
        self.collect_policy = self.policy

    @property
    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])

    def fork_lr(self, before: Mapping[str, Any], after: Mapping[str, Any], iteration: int) -> str | None:
        """`variant.dagger.lr` where it changed (the student's rate)."""
        new = float(after["variant"]["dagger"]["lr"])
        if new == float(before["variant"]["dagger"]["lr"]):
            return None
        return self._set_lr(new, "variant.dagger.lr")

    def beta(self, iteration: int) -> float:
        """Probability of executing the teacher's action in `iteration` (1-based): linear decay to 0."""
        start, span = float(self.cfg["beta_start"]), int(self.cfg["beta_decay_iterations"])
        if span <= 0:
            return 0.0
        return max(0.0, start * (1.0 - (iteration - 1) / span))

    def begin_iteration(self, iteration: int) -> None:
        """The mixture's beta for the batch of `iteration`."""
        self.policy.module.beta = self.beta(iteration)

    def update(self, batch: TensorDictBase, generator: torch.Generator | None = None) -> dict[str, float]:
        flat = batch.select("policy", "teacher_action", "student_action").reshape(-1)
        # before the update: how far the acting student was from its labels (squared error per action dim)
        action_err = float((flat["student_action"] - flat["teacher_action"]).pow(2).mean())
        data = TensorDict({"policy": flat["policy"], "action": flat["teacher_action"]}, batch_size=flat.batch_size)
        total, steps = 0.0, 0
        for mb in minibatches(data, self.cfg["num_epochs"], self.cfg["num_minibatches"], generator):
            loss = self.loss(mb)["loss_bc"]
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.params, float(self.cfg["max_grad_norm"]))
            self.optimizer.step()
            total += float(loss.detach())
            steps += 1
        self.student.actor_norm.update(flat["policy"])
        return {"dagger/loss": total / steps, "dagger/action_err": action_err, "dagger/beta": self.policy.module.beta,
                "lr": self.lr}

    def actor_state(self) -> dict[str, Any]:
        return self.student.actor.state_dict()

    def state_dict(self) -> dict[str, Any]:
        return {"actor": self.student.actor.state_dict(), "optimizer": self.optimizer.state_dict(),
                "mixture_rng": self.policy.module.generator.get_state()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.student.actor.load_state_dict(state["actor"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.policy.module.generator.set_state(state["mixture_rng"])
