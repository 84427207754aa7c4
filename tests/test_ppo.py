"""PPO pieces against hand-computed numbers, and one real learning test on a tiny MuJoCo task."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torch import distributions as D
from torchrl.objectives import KLAdaptiveLR

from blinddex.algos.normalizer import EmpiricalNormalization
from blinddex.algos.ppo import PPO, gaussian_kl, make_networks
from conftest import TINY, fake_batch as _batch

def test_gaussian_kl_matches_closed_form():
    # 1-D by hand: KL(N(0,1) || N(1,2)) = log 2 + (1 + 1) / 8 - 1/2
    kl = gaussian_kl(torch.tensor([[0.0]]), torch.tensor([[1.0]]), torch.tensor([[1.0]]), torch.tensor([[2.0]]))
    assert kl.item() == pytest.approx(math.log(2.0) + 2.0 / 8.0 - 0.5, abs=1e-6)
    g = torch.Generator().manual_seed(0)
    mu0, mu1 = torch.randn(5, 3, generator=g), torch.randn(5, 3, generator=g)
    s0, s1 = torch.rand(5, 3, generator=g) + 0.5, torch.rand(5, 3, generator=g) + 0.5
    ref = D.kl_divergence(D.Independent(D.Normal(mu0, s0), 1), D.Independent(D.Normal(mu1, s1), 1))
    assert torch.allclose(gaussian_kl(mu0, s0, mu1, s1), ref, atol=1e-5)


def test_kl_adaptive_lr_rule():
    """RSL-RL: KL > 2 target -> lr / 1.5; 0 < KL < target / 2 -> lr * 1.5; clamp to [1e-5, 1e-2]."""
    p = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.Adam([p], lr=3e-4)
    sched = KLAdaptiveLR(opt, target_kl=0.015)
    lr = lambda: opt.param_groups[0]["lr"]  # noqa: E731
    sched.step(0.031)
    assert lr() == pytest.approx(2e-4)
    sched.step(0.0074)
    assert lr() == pytest.approx(3e-4)
    sched.step(0.015)  # inside the band: unchanged
    sched.step(0.0)  # exactly zero: unchanged
    assert lr() == pytest.approx(3e-4)
    for _ in range(40):
        sched.step(1.0)
    assert lr() == pytest.approx(1e-5)
    for _ in range(40):
        sched.step(1e-6)
    assert lr() == pytest.approx(1e-2)


def test_loss_reports_analytic_kl_and_clipped_mse_value_loss():
    torch.manual_seed(0)
    nets = make_networks(3, 4, 2, TINY)
    ppo = PPO(nets, TINY)
    td = _batch(nets).reshape(-1)
    td["advantage"] = torch.randn(32, 1)
    td["value_target"] = torch.randn(32, 1)
    with torch.no_grad():
        v_now = nets.critic(td.clone())["state_value"]
    td["state_value"] = v_now + torch.linspace(-0.5, 0.5, 32)[:, None]  # stored (old) values
    out = ppo.loss(td)
    assert out["kl"].item() == pytest.approx(0.0, abs=1e-7)  # same parameters as at collection
    # value loss by hand: max((v - R)^2, (v_old + clip(v - v_old, +-0.2) - R)^2), mean, times value_coef
    v_old, r = td["state_value"], td["value_target"]
    clipped = v_old + (v_now - v_old).clamp(-0.2, 0.2)
    expected = torch.maximum((v_now - r) ** 2, (clipped - r) ** 2).mean()
    assert out["loss_critic"].item() == pytest.approx(expected.item(), rel=1e-5)
    # move the policy mean by a known amount: the analytic KL follows
    with torch.no_grad():
        last = nets.actor.module[0][0].module[1][-1]
        last.bias += torch.tensor([0.3, -0.4])
    out = ppo.loss(td)
    assert out["kl"].item() == pytest.approx((0.3**2 + 0.4**2) / 2.0, rel=1e-4)  # std 1: |dmu|^2 / 2


def test_gae_normalizes_advantages_over_the_batch_and_keeps_returns():
    torch.manual_seed(0)
    nets = make_networks(3, 4, 2, TINY)
    ppo = PPO(nets, {**TINY, "gamma": 0.5, "lam": 0.5})
    # one env, three steps: rewards 1, 2, 3, done at the end (terminated), values read from the critic
    td = TensorDict({
        "policy": torch.zeros(1, 3, 3), "critic": torch.randn(1, 3, 4),
        "next": TensorDict({
            "critic": torch.randn(1, 3, 4), "reward": torch.tensor([[[1.0], [2.0], [3.0]]]),
            "done": torch.tensor([[[False], [False], [True]]]), "terminated": torch.tensor([[[False], [False], [True]]]),
        }, batch_size=[1, 3]),
    }, batch_size=[1, 3])
    with torch.no_grad():
        v = nets.critic(td.clone())["state_value"][0, :, 0]
        v_next = nets.critic(td["next"].clone())["state_value"][0, :, 0]
        ppo.gae(td)
    g, lam = 0.5, 0.5
    d2 = 3.0 - v[2]  # terminal: no bootstrap
    d1 = 2.0 + g * v_next[1] - v[1]
    d0 = 1.0 + g * v_next[0] - v[0]
    a2 = d2
    a1 = d1 + g * lam * a2
    a0 = d0 + g * lam * a1
    raw = torch.stack([a0, a1, a2])
    assert torch.allclose(td["value_target"][0, :, 0], raw + v, atol=1e-5)  # returns are unnormalized
    norm = (raw - raw.mean()) / raw.std()
    assert torch.allclose(td["advantage"][0, :, 0], norm, atol=1e-4)


def test_first_minibatch_is_on_policy_and_normalizer_updates_after():
    torch.manual_seed(0)
    nets = make_networks(3, 4, 2, TINY)
    ppo = PPO(nets, TINY)
    batch = _batch(nets, n=64)
    kls = []
    forward = ppo.loss.forward

    def spy(td):
        out = forward(td)
        kls.append(out["kl"].item())
        return out

    ppo.loss.forward = spy
    count = int(nets.actor_norm.count)
    stats = ppo.update(batch)
    assert kls[0] == pytest.approx(0.0, abs=1e-7)
    assert len(kls) == TINY["num_epochs"] * TINY["num_minibatches"]
    assert stats["lr"] != TINY["lr"]  # the schedule acted
    assert int(nets.actor_norm.count) == count + 64
    assert torch.allclose(nets.actor_norm.mean, batch["policy"].reshape(-1, 3).mean(0), atol=1e-6)


def test_state_independent_std_starts_at_one():
    nets = make_networks(3, 4, 5, TINY)
    assert torch.equal(nets.action_std(), torch.ones(5))
    td = TensorDict({"policy": torch.randn(7, 3)}, batch_size=[7])
    out = nets.actor(td)
    assert torch.equal(out["scale"], torch.ones(7, 5))


def test_empirical_normalization():
    g = torch.Generator().manual_seed(0)
    x1, x2 = torch.randn(100, 3, generator=g) * 3 + 1, torch.randn(50, 3, generator=g) * 0.5 - 2
    norm = EmpiricalNormalization(3, eps=1e-2)
    norm.update(x1)
    norm.update(x2)
    allx = torch.cat([x1, x2])
    assert torch.allclose(norm.mean, allx.mean(0), atol=1e-5)
    assert torch.allclose(norm.var, allx.var(0, unbiased=False), atol=1e-4)
    y = torch.randn(4, 3, generator=g)
    assert torch.allclose(norm(y), (y - allx.mean(0)) / (allx.var(0, unbiased=False).sqrt() + 1e-2), atol=1e-5)
    assert set(norm.state_dict()) == {"mean", "var", "count"}  # saved with checkpoints


def test_ppo_learns_tiny_mujoco_task():
    """PPO drives a point mass to random targets: the mean step reward rises well above a random policy's."""
    from tiny_env import PointMassEnv
    from torchrl.collectors import Collector

    torch.manual_seed(0)
    env = PointMassEnv(num_envs=64, episode_steps=50, seed=0)
    nets = make_networks(2, 2, 1, TINY)
    ppo = PPO(nets, TINY)
    collector = Collector(env, nets.actor, frames_per_batch=64 * 50, total_frames=64 * 50 * 45,
                          auto_register_policy_transforms=False)
    rewards = []
    for batch in collector:
        rewards.append(batch["next", "reward"].mean().item())
        ppo.update(batch)
    collector.shutdown()
    first, last = sum(rewards[:3]) / 3, sum(rewards[-3:]) / 3
    assert first < -0.25  # random actions: about -0.33 (mean squared distance to the target)
    assert last > -0.12, rewards


def test_the_kl_rule_waits_for_adaptive_from_and_keeps_its_floor():
    """Before iteration `adaptive_from` the lr stays at `lr` whatever the KL; from it on the rule acts, down to
    `min_lr`."""
    torch.manual_seed(0)
    cfg = {**TINY, "schedule": "adaptive", "adaptive_from": 3, "min_lr": 1e-4, "lr": 3e-4}
    nets = make_networks(3, 4, 2, cfg)
    ppo = PPO(nets, cfg)
    g = torch.Generator().manual_seed(0)
    for it in (1, 2):
        ppo.begin_iteration(it)
        td = _batch(nets)
        with torch.no_grad():  # a large mean shift since collection: KL far above the target
            td["loc"] = td["loc"] + 3.0
        stats = ppo.update(td, generator=g)
        assert stats["kl"] > 2 * cfg["desired_kl"] and ppo.lr == pytest.approx(3e-4), it
    ppo.begin_iteration(3)
    td = _batch(nets)
    td["loc"] = td["loc"] + 3.0
    ppo.update(td, generator=g)
    assert ppo.lr == pytest.approx(1e-4)  # 3e-4 / 1.5 / 1.5 ... clamped at min_lr


def _teacher_batch(nets, n=256):
    """`fake_batch` plus the teacher's input: the student's input and a constant column."""
    batch = _batch(nets, n=n)
    batch["teacher_policy"] = torch.cat([batch["policy"], torch.ones(n, 1, 1)], -1)
    return batch


def _kick_err(nets, teacher, batch) -> float:
    from blinddex.algos.teacher import mean_network

    with torch.no_grad():
        mu = mean_network(nets)(batch["policy"].reshape(-1, 3))
        mu_t = mean_network(teacher)(batch["teacher_policy"].reshape(-1, 4))
    return float((mu - mu_t).pow(2).mean())


def test_kickstart_pulls_the_actor_to_a_frozen_teacher_and_fades_on_its_ramp():
    """algo.kickstart: the actor's mean moves to the teacher's action on the teacher's input (PPO alone does not);
    the coefficient is held to the ramp's start, halves across a 2-iteration ramp, is 0 after it and during the
    critic warm-up; the teacher never changes."""
    torch.manual_seed(0)
    results = {}
    for kick in (None, {"coef": 10.0, "ramp_iterations": [7, 8]}):
        torch.manual_seed(0)
        nets, teacher = make_networks(3, 4, 2, TINY), make_networks(4, 4, 2, TINY)
        before = {k: v.clone() for k, v in teacher.actor.state_dict().items()}
        ppo = PPO(nets, {**TINY, "kickstart": kick, "critic_warmup_iterations": 1})
        ppo.teacher = teacher
        batch = _teacher_batch(nets)
        err0, coefs = _kick_err(nets, teacher, batch), []
        for it in range(1, 10):
            ppo.begin_iteration(it)
            stats = ppo.update(batch)
            coefs.append(stats.get("kickstart/coef"))
            if it == 6:
                results[kick is None] = _kick_err(nets, teacher, batch) / err0
            assert ("kickstart/loss" in stats) == (kick is not None and 1 < it < 8), (it, stats)
        for k, v in teacher.actor.state_dict().items():
            assert torch.equal(v, before[k]), k
    assert coefs == [0.0, 10.0, 10.0, 10.0, 10.0, 10.0, 5.0, 0.0, 0.0]
    assert results[False] < 0.2 and results[True] > 0.5, results  # kickstarted: the error falls 5x; PPO alone: not


def test_kickstart_without_a_teacher_is_one_clear_error():
    from blinddex.errors import ConfigError

    nets = make_networks(3, 4, 2, TINY)
    ppo = PPO(nets, {**TINY, "kickstart": {"coef": 1.0, "ramp_iterations": [5, 6]}})
    with pytest.raises(ConfigError, match="no teacher"):
        ppo.update(_teacher_batch(nets, n=16))
