"""PPO with the paper's RSL-RL semantics, built from TorchRL modules.

What TorchRL provides and we configure: `ClipPPOLoss` (surrogate clip 0.2, MSE value loss clipped at 0.2,
entropy bonus), `GAE` (average_gae=True standardizes advantages over the whole batch before the epochs, and
`value_target` stays the unnormalized return), `KLAdaptiveLR` (the RSL-RL learning-rate rule).
What we add (`RslPPOLoss`): the analytic Gaussian KL(old || new) per minibatch, computed from the stored
`loc`/`scale`, which drives the learning rate *before* each minibatch's step — TorchRL's `kl_approx` is a
sampled estimate that can be negative.

Empirical normalization (one deliberate timing difference from RSL-RL): the running statistics absorb every
collected observation right *after* each update, instead of step by step during the rollout. The rollout
and the update then see the same normalizer, so the update starts exactly on-policy (ratio 1, KL 0).
RSL-RL's per-step updates shift the network's inputs between rollout and update; with few environments
(the CPU scales) that shift alone reads as a KL above the target and drives the adaptive lr to its floor.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss, KLAdaptiveLR
from torchrl.objectives.value import GAE

from blinddex.algos.learner import Learner
from blinddex.algos.minibatch import minibatches
from blinddex.algos.normalizer import EmpiricalNormalization
from blinddex.algos.precision import AutocastMLP
from blinddex.algos.teacher import load_teacher, mean_network, restore_teacher
from blinddex.envs.events import fading, parse_ramped
from blinddex.errors import ConfigError

# the body groups `algo.init_noise_std` may name (any other key is a regular expression over the joint names)
JOINT_GROUPS = {"legs": r".*_(hip|knee|ankle)_.*", "waist": r"waist_.*", "arms": r".*_(shoulder|elbow|wrist)_.*"}


def gaussian_kl(loc_old, scale_old, loc_new, scale_new) -> torch.Tensor:
    """KL(N(old) || N(new)) of diagonal Gaussians, summed over the last (action) dimension."""
    return torch.sum(
        torch.log(scale_new / scale_old)
        + (scale_old.pow(2) + (loc_old - loc_new).pow(2)) / (2.0 * scale_new.pow(2))
        - 0.5,
        dim=-1,
    )


class RslPPOLoss(ClipPPOLoss):
    """ClipPPOLoss that also reports `kl`: the analytic KL(old || new) averaged over the minibatch, and keeps the
    new mean action of its last forward as `last_loc` (with its graph: the kickstarting term's input)."""

    def _log_weight(self, tensordict, adv_shape):
        log_weight, dist, kl_approx, *rest = super()._log_weight(tensordict, adv_shape=adv_shape)
        self._last_dist = dist
        return (log_weight, dist, kl_approx, *rest)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        out = super().forward(tensordict)
        dist = self._last_dist
        self._last_dist = None
        self.last_loc = dist.base_dist.loc
        with torch.no_grad():
            new_loc, new_scale = dist.base_dist.loc, dist.base_dist.scale
            kl = gaussian_kl(tensordict.get("loc"), tensordict.get("scale"), new_loc, new_scale)
            out.set("kl", kl.mean())
        return out


def mlp(in_dim: int, out_dim: int, hidden: list[int]) -> nn.Module:
    """ELU MLP with the given hidden sizes (fp32 unless `precision.apply_precision` switches it to bf16)."""
    return AutocastMLP(in_features=in_dim, out_features=out_dim, num_cells=list(hidden), activation_class=nn.ELU)


@dataclass
class Networks:
    """The actor (Gaussian policy), the critic and their normalizers."""

    actor: ProbabilisticActor
    critic: ValueOperator
    actor_norm: EmpiricalNormalization
    critic_norm: EmpiricalNormalization
    std: AddStateIndependentNormalScale

    def to(self, device: torch.device | str) -> "Networks":
        """Move every parameter and normalizer statistic to `device` (in place; the same Parameter objects)."""
        self.actor.to(device)
        self.critic.to(device)
        return self

    def action_std(self) -> torch.Tensor:
        """The learned state-independent action std (one per action dimension)."""
        return self.std.state_independent_scale.detach()


def make_networks(policy_dim: int, critic_dim: int, action_dim: int, cfg: Mapping[str, Any]) -> Networks:
    """Actor N(mu(norm(policy)), diag(std)) with a learned state-independent std; critic V(norm(critic))."""
    actor_norm = EmpiricalNormalization(policy_dim, eps=float(cfg["normalizer_eps"]))
    critic_norm = EmpiricalNormalization(critic_dim, eps=float(cfg["normalizer_eps"]))
    loc_net = TensorDictModule(
        nn.Sequential(actor_norm, mlp(policy_dim, action_dim, cfg["actor_hidden"])), in_keys=["policy"], out_keys=["loc"]
    )
    # RSL-RL's "scalar" std: the parameter is the std itself (no exp / softplus), initialized to init_noise_std;
    # a per-joint mapping is written by `init_action_std`, which knows the joint names (a loaded checkpoint's
    # std replaces either)
    init = cfg["init_noise_std"]
    std = AddStateIndependentNormalScale(action_dim, scale_mapping="none",
                                         init_value=1.0 if isinstance(init, Mapping) else float(init))
    scale = TensorDictModule(
        std,
        in_keys=["loc"],
        out_keys=["loc", "scale"],
    )
    actor = ProbabilisticActor(
        TensorDictSequential(loc_net, scale),
        in_keys=["loc", "scale"],
        distribution_class=IndependentNormal,
        return_log_prob=True,
    )
    critic = ValueOperator(nn.Sequential(critic_norm, mlp(critic_dim, 1, cfg["critic_hidden"])), in_keys=["critic"])
    return Networks(actor, critic, actor_norm, critic_norm, std)


def init_action_bias(nets: Networks, start: int, value: float) -> None:
    """Set the actor's initial mean of actions `start:` (the last layer's bias): +VS starts its gain logits at
    `value` instead of 0."""
    last = [m for m in nets.actor.modules() if isinstance(m, nn.Linear)][-1]
    with torch.no_grad():
        last.bias[start:] = float(value)


def joint_keys(spec: Mapping[str, Any], joint_names: Sequence[str], where: str) -> dict[str, str | None]:
    """{joint: the first key of `spec` that matches it, or None} for a mapping keyed by body groups of
    `JOINT_GROUPS` or regular expressions (full match) over the joint names; a key that is neither, or that
    matches no joint, is an error naming the keys allowed (`where`: the config key)."""
    choices = f"groups {', '.join(JOINT_GROUPS)} or a regular expression over the joint names"
    patterns = {}
    for key in spec:
        try:
            patterns[key] = re.compile(JOINT_GROUPS.get(key, key))
        except re.error as exc:
            raise ConfigError(f"{where}: {key!r} is neither a body group nor a regular expression ({exc}); "
                              f"keys: {choices}") from None
    unused = [k for k, p in patterns.items() if not any(p.fullmatch(j) for j in joint_names)]
    if unused:
        raise ConfigError(f"{where}: {', '.join(map(repr, unused))} matches no joint; keys: {choices} "
                          f"({', '.join(joint_names)})")
    return {j: next((k for k, p in patterns.items() if p.fullmatch(j)), None) for j in joint_names}


def action_std_per_joint(spec: Mapping[str, Any], joint_names: Sequence[str]) -> torch.Tensor:
    """The initial action std (len(joint_names),) of a mapping `{group or joint-name regex: std}`: a body group
    of `JOINT_GROUPS` or a regular expression (full match); each joint takes the first key that matches it.
    A key that matches no joint, a joint no key matches, or a std that is not a positive number is an error."""
    where = "algo.init_noise_std"
    for key, value in spec.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ConfigError(f"{where}.{key}={value!r} is not allowed: an action std is a number > 0")
    keys = joint_keys(spec, joint_names, where)
    unmatched = [j for j, k in keys.items() if k is None]
    if unmatched:
        raise ConfigError(f"{where}: every joint needs an std, these match no key: {', '.join(unmatched)} "
                          f"(keys: groups {', '.join(JOINT_GROUPS)} or a regular expression over the joint names)")
    return torch.tensor([float(spec[keys[j]]) for j in joint_names])


def init_action_mean(nets: Networks, spec: Any, joint_names: Sequence[str]) -> None:
    """The actor's initial mean action per joint (`algo.init_action_mean`: {body group, joint name or regex:
    value in action units}, first match wins; null: nothing to do): the last layer's bias of each matched
    joint is set to its value, so a fresh policy starts by commanding q_default + action_scale x value there (a
    pose several action units from 0 that the exploration noise would take long to find); the other joints
    keep theirs. Applied after a warm start, whose bias it overwrites for those joints. A key that matches no
    joint is an error naming the keys allowed."""
    if not spec:
        return
    keys = joint_keys(spec, joint_names, "algo.init_action_mean")
    last = [m for m in nets.actor.modules() if isinstance(m, nn.Linear)][-1]
    with torch.no_grad():
        for i, joint in enumerate(joint_names):
            if keys[joint] is not None:
                last.bias[i] = float(spec[keys[joint]])


def init_action_std(nets: Networks, spec: Any, joint_names: Sequence[str]) -> None:
    """A per-joint initial action std (`algo.init_noise_std` a mapping, see `action_std_per_joint`); with +VS
    each joint's gain logit starts at its joint's std. A number was set by `make_networks`: nothing to do."""
    if not isinstance(spec, Mapping):
        return
    per_joint = action_std_per_joint(spec, joint_names)
    param = nets.std.state_independent_scale
    with torch.no_grad():
        param.copy_(per_joint.repeat(param.shape[-1] // len(per_joint)).to(param))


def parse_kickstart(entry) -> tuple[float, tuple[int, int]] | None:
    """`algo.kickstart`: (coef, [start, full]) or None (off)."""
    return parse_ramped(entry, "algo.kickstart", "coef", lambda v: v > 0.0, "a number > 0 (null switches the term off)",
                        "kickstarting term")


class PPO(Learner):
    """One PPO learner: GAE over the collected [N, T] batch, then epochs x minibatches of RslPPOLoss.

    Kickstarting (`algo.kickstart`, off in the paper): each minibatch's loss also has
    coef * mean_samples |mu(policy) - mu_teacher(teacher_policy)|^2, the squared distance (summed over the action
    dimensions) of the actor's mean action to a frozen teacher's deterministic action on the teacher's own input
    (DAgger's label, on the states PPO visits); coef holds before the ramp's start and fades linearly to 0 at its
    end. Summed, not averaged, over the action dimensions, so that a dimension's pull, 2 (mu - mu_teacher), does
    not shrink with their number (29 on the G1) beside PPO's, |A| (a - mu) / std^2 (~7 |A| at a std of 0.15). The
    term's pull counts in each minibatch's KL, so under the adaptive schedule a strong coef also lowers the rate
    PPO's own step gets (and the gradient clip shares one norm between the two). The teacher is `teacher` (a run
    directory or checkpoint; null: the same task and seed's privileged run), a PPO or DAgger run without +SE.
    """

    name = "ppo"
    progress_keys = {"lr": "lr_mean", "kl": "kl"}

    @classmethod
    def prepare(cls, cfg):
        if parse_kickstart(cfg["algo"].get("kickstart")) is None:
            return None
        return load_teacher(cfg, learners=("ppo", "dagger"), who="algo.kickstart learns from a teacher")

    @classmethod
    def teacher_variant(cls, prepared):
        return None if prepared is None else prepared[0]["variant"]

    @classmethod
    def build(cls, cfg, env, nets, prepared, iterations: int, seed: int) -> "PPO":
        learner = cls(nets, cfg["algo"])
        if prepared is not None:
            learner.teacher = restore_teacher(prepared, env, next(nets.actor.parameters()).device)
            learner.teacher_path = str(prepared[2].resolve())
        return learner

    LOSS_KEYS = ("policy", "critic", "action", "loc", "scale", "action_log_prob", "advantage", "value_target",
                 "state_value")

    def __init__(self, nets: Networks, cfg: Mapping[str, Any]):
        self.nets = nets
        self.cfg = cfg
        self.gae = GAE(
            gamma=float(cfg["gamma"]),
            lmbda=float(cfg["lam"]),
            value_network=nets.critic,
            average_gae=True,  # batch-level advantage normalization (RSL-RL default), before the epochs
        )
        self.loss = RslPPOLoss(
            nets.actor,
            nets.critic,
            clip_epsilon=float(cfg["clip"]),
            entropy_coeff=float(cfg["entropy_coef"]),
            critic_coeff=float(cfg["value_coef"]),
            loss_critic_type="l2",  # MSE (TorchRL's default is smooth_l1)
            clip_value=float(cfg["clip"]),  # RSL-RL clips the value loss with the surrogate's clip
            normalize_advantage=False,  # already normalized over the whole batch by GAE
        )
        self.params = list(nets.actor.parameters()) + list(nets.critic.parameters())
        self.optimizer = torch.optim.Adam(self.params, lr=float(cfg["lr"]))
        self.schedule = (KLAdaptiveLR(self.optimizer, target_kl=float(cfg["desired_kl"]),
                                      min_lr=float(cfg.get("min_lr", 1e-5)))
                         if cfg["schedule"] == "adaptive" else None)
        # the KL rule acts from this iteration on; before it the lr stays at `lr` (1 = from the start, the paper)
        self.adaptive_from = int(cfg.get("adaptive_from", 1))
        # critic warm-up: iterations 1..N update only the critic (the runner updates the estimator as always);
        # the actor, its std and its input normalizer stay exactly as they were, and the lr stays put
        self.critic_warmup = int(cfg.get("critic_warmup_iterations", 0))
        self.kickstart = parse_kickstart(cfg.get("kickstart"))
        self.teacher: Networks | None = None  # set by `build` (or a test) when kickstarting
        self.iteration = 1
        self.collect_policy = nets.actor

    def kickstart_coef(self) -> float:
        """The kickstarting term's weight in this iteration (0: off, faded out, or the critic warming up)."""
        if self.kickstart is None or self.iteration <= self.critic_warmup:
            return 0.0
        return fading(self.kickstart, self.iteration)

    def begin_iteration(self, iteration: int) -> None:
        self.iteration = iteration

    @property
    def lr(self) -> float:
        return float(self.optimizer.param_groups[0]["lr"])

    def update(self, batch: TensorDictBase, generator: torch.Generator | None = None) -> dict[str, float]:
        """One PPO update on a collected batch [N, T], then the normalizers absorb its observations.

        Returns the mean losses, KL, entropy and clip fraction over minibatches, and the lr after the update.
        During the critic warm-up (`algo.critic_warmup_iterations`) only the critic's loss is stepped and only the
        critic's normalizer absorbs the batch.
        """
        warmup = self.iteration <= self.critic_warmup
        coef = self.kickstart_coef()
        with torch.no_grad():
            self.gae(batch)
        # only what the loss reads: minibatch indexing then copies 9 tensors, not the whole rollout
        flat = batch.select(*self.LOSS_KEYS, *(("teacher_policy",) if coef > 0.0 else ())).reshape(-1)
        if coef > 0.0:
            if self.teacher is None:
                raise ConfigError("algo.kickstart is set but this PPO learner has no teacher (build it with PPO.build)")
            with torch.no_grad():  # the labels, once per batch (the teacher is frozen)
                flat.set("teacher_action", mean_network(self.teacher)(flat.pop("teacher_policy")))
        sums: dict[str, float] = {}
        count = 0
        for mb in minibatches(flat, self.cfg["num_epochs"], self.cfg["num_minibatches"], generator):
            out = self.loss(mb)
            if self.schedule is not None and self.iteration >= self.adaptive_from and not warmup:
                self.schedule.step(out["kl"])  # from this minibatch's KL
            if warmup:  # the actor's parameters get no gradient (None): Adam leaves them and their state alone
                loss = out["loss_critic"]
            else:
                loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                if coef > 0.0:
                    kick = (self.loss.last_loc - mb.get("teacher_action")).pow(2).sum(-1).mean()
                    loss = loss + coef * kick
                    sums["kickstart/loss"] = sums.get("kickstart/loss", 0.0) + float(kick.detach())
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.params, float(self.cfg["max_grad_norm"]))
            self.optimizer.step()
            for key in ("loss_objective", "loss_critic", "loss_entropy", "kl", "entropy", "clip_fraction"):
                sums[key] = sums.get(key, 0.0) + float(out[key].detach())
            sums["lr_mean"] = sums.get("lr_mean", 0.0) + self.lr  # the rate this minibatch stepped with
            count += 1
        if not warmup:
            self.nets.actor_norm.update(flat.get("policy"))
        self.nets.critic_norm.update(flat.get("critic"))
        stats = {k: v / count for k, v in sums.items()}
        stats["lr"] = self.lr
        stats["action_std"] = float(self.nets.action_std().mean())
        if self.critic_warmup:
            stats["critic_warmup"] = float(warmup)
        if self.kickstart is not None:
            stats["kickstart/coef"] = coef
        return stats

    def fork_lr(self, before: Mapping[str, Any], after: Mapping[str, Any], iteration: int) -> str | None:
        """`algo.lr` where it changed, or where the KL rule does not act at `iteration` (the rate is `lr` there,
        not the source's adapted one); else the loaded rate goes on, as in any resume."""
        new = float(after["algo"]["lr"])
        rule = self.schedule is not None and iteration >= self.adaptive_from
        if (rule and new == float(before["algo"]["lr"])) or (not rule and self.lr == new):
            return None
        return self._set_lr(new, "algo.lr" if rule else f"algo.lr, the KL rule not acting at iteration {iteration}")

    def actor_state(self) -> dict[str, Any]:
        return self.nets.actor.state_dict()

    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.nets.actor.state_dict(),
            "critic": self.nets.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.nets.actor.load_state_dict(state["actor"])
        self.nets.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
