"""The proprioceptive state estimator: gradient isolation, PPO's lr, learning, the error metric."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from conftest import TINY, fake_batch as _batch

from blinddex.algos.estimator import Estimator, EstimatorLearner
from blinddex.algos.ppo import PPO, make_networks

EST = dict(hidden=[32, 32], input_eps=1e-2, target_eps=1e-4)


def _with_target(td, dim=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    td["estimator_target"] = torch.randn(*td.batch_size, dim, generator=g)
    return td


def test_gradients_are_isolated_both_ways():
    torch.manual_seed(0)
    nets = make_networks(3, 4, 2, TINY)
    ppo = PPO(nets, TINY)
    learner = EstimatorLearner(3, 4, EST, TINY)
    td = _with_target(_batch(nets, n=16)).reshape(-1)
    policy_params = list(nets.actor.parameters()) + list(nets.critic.parameters())
    est_params = list(learner.estimator.parameters())

    learner.loss(td)["loss_estimator"].backward()
    assert all(p.grad is None for p in policy_params)
    assert all(p.grad is not None for p in learner.estimator.net.parameters())

    learner.optimizer.zero_grad(set_to_none=True)
    with torch.no_grad():
        ppo.gae(td)
    out = ppo.loss(td)
    (out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]).backward()
    assert all(p.grad is None for p in est_params)
    assert any(p.grad is not None for p in policy_params)


def test_estimator_lr_follows_ppo_and_normalizers_absorb_the_batch():
    learner = EstimatorLearner(3, 4, EST, TINY)
    td = _with_target(TensorDict({"policy": torch.randn(8, 6, 3)}, batch_size=[8, 6]))
    for lr in (1.23e-4, 7e-3):
        stats = learner.update(td, lr=lr)
        assert learner.lr == lr and stats["estimator/lr"] == lr
    assert int(learner.estimator.target_norm.count) == 2 * 48
    assert torch.allclose(learner.estimator.target_norm.mean, td["estimator_target"].reshape(-1, 4).mean(0), atol=1e-5)


def test_estimator_learns_a_decodable_target():
    """Targets that are a fixed function of the input: the standardized error falls far below 1."""
    g = torch.Generator().manual_seed(0)
    w = torch.randn(6, 3, generator=g)
    learner = EstimatorLearner(6, 3, EST, {**TINY, "num_epochs": 5})
    errs = []
    for _ in range(40):
        x = torch.randn(64, 4, 6, generator=g) * 2.0 + 1.0
        td = TensorDict({"policy": x, "estimator_target": torch.tanh(x @ w) * 5.0 - 2.0}, batch_size=[64, 4])
        errs.append(learner.update(td, lr=1e-3, generator=g)["estimator/err"])  # error before each update
    assert errs[0] > 0.5 and errs[-1] < 0.25, errs  # predicting the mean scores 1.0


def test_error_metric_definition_and_units():
    est = Estimator(2, 2, [8])
    with torch.no_grad():  # a network that predicts the standardized mean (0) everywhere
        for p in est.net.parameters():
            p.zero_()
    est.target_norm.update(torch.tensor([[0.0, 10.0], [2.0, 30.0]]))  # mean (1, 20), std (1, 10)
    learner = EstimatorLearner(2, 2, EST, TINY, groups={"a": slice(0, 1), "b": slice(1, 2)})
    learner.estimator = est
    td = TensorDict({"policy": torch.zeros(1, 2), "estimator_target": torch.tensor([[3.0, 20.0]])}, batch_size=[1])
    err = learner.errors(td)
    # standardized target (2/(1+1e-4), 0): MSE over the two dims = 2^2 / 2
    assert abs(err["err"] - 2.0) < 1e-3
    assert abs(err["rmse_a"] - 2.0) < 1e-3 and abs(err["rmse_b"]) < 1e-3  # estimate = the mean, in units
