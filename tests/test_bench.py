"""The benchmark's quick mode runs end to end and reports every figure the throughput issue asks for."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import torch


@pytest.mark.bench  # the bench tier (`pytest -m bench`, .ci/run after the default suite)
def test_bench_quick_reports_all_figures(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "blinddex.bench", "--quick", "--silent", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, env={**os.environ, "RL_WARNINGS": "0"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    assert json.loads(proc.stdout[proc.stdout.index("{"):]) == res  # the same JSON on stdout
    for key in ("raw_steps_per_s", "env_steps_per_s", "collector_vs_raw", "vs_torchrl_mujocoenv",
                "thread_scaling", "ppo_update_vs_torch", "machine", "targets"):
        assert key in res, key
    assert any(k.startswith("rss_gib_") for k in res)
    # ratios are the quotients of the reported rates (no hidden constants)
    assert abs(res["collector_vs_raw"] - res["env_steps_per_s"] / res["raw_steps_per_s"]) < 2e-3
    d = res["detail"]
    assert abs(res["thread_scaling"] - res["env_steps_per_s"] / d["env_steps_per_s_1thread"]) < 2e-3
    assert abs(res["ppo_update_vs_torch"] - d["ppo_update_s"] / d["ppo_update_plain_torch_s"]) < 2e-3
    assert res["machine"]["cores"] == os.cpu_count() and res["machine"]["envs"] == 32
    # the whole training iteration (quick mode: 16 envs): its parts add up, and train_vs_raw is their quotient
    assert res["precision"] in ("fp32", "bf16") and res["device"] == "cpu"
    it = res["iteration"][f"quick_{res['precision']}"]
    # (each figure is rounded to 4 significant digits: the sum agrees to ~1e-3 of its size)
    parts = it["collect_s"] + it["ppo_update_s"] + it["estimator_update_s"]
    assert abs(it["iteration_s"] - parts) < 2e-3 * it["iteration_s"]
    assert abs(res["train_vs_raw"] - it["train_frames_per_s"] / it["raw_frames_per_s"]) < 2e-3
    assert "quick_fp32" in res["iteration"]  # fp32 is always measured beside the chosen precision
    # the matmul lower bound of the update, and the ceiling it puts on train_vs_raw, from the reported figures
    bound = it["update_matmul_bound_s"]
    assert 0 < bound and it["matmul_gflops"] > 0
    assert abs(res["update_vs_matmul_bound"] - (it["ppo_update_s"] + it["estimator_update_s"]) / bound) < 2e-3 * res["update_vs_matmul_bound"]
    assert abs(res["train_vs_raw_ceiling"] - 1 / (1 + bound * it["raw_frames_per_s"] / (16 * 24))) < 2e-3
    # (whether train_vs_raw stays under its ceiling compares rates timed at different moments: a benchmark
    # figure on a shared machine, not a test assertion)
    assert 0 < res["train_vs_raw_ceiling"] < 1


def test_update_flops_by_hand():
    """One epoch of PPO + estimator on 10 samples with one-hidden-layer nets, counted by hand."""
    from blinddex.bench import mlp_macs, update_flops

    assert mlp_macs(3, [4, 5], 2) == (3 * 4 + 4 * 5 + 5 * 2, 12)
    cfg = {"algo": {"num_epochs": 1, "actor_hidden": [8], "critic_hidden": [6]}, "estimator": {"hidden": [4]}}
    pd, cd, ad, td = 5, 7, 2, 3
    actor, critic, est = 5 * 8 + 8 * 2, 7 * 6 + 6 * 1, 5 * 4 + 4 * 3
    train = 2 * 10 * ((3 * actor - 5 * 8) + (3 * critic - 7 * 6) + (3 * est - 5 * 4))
    extra = 2 * 2 * 10 * critic + 2 * 2 * 10 * est  # GAE's value passes, the estimator's error pass
    assert update_flops(cfg, (pd, cd, ad, td), 10) == train + extra


def test_plain_torch_reference_matches_the_learner_on_one_minibatch():
    """The benchmark's plain-torch PPO computes the same first-minibatch loss terms as blinddex's learner
    (same weights, same batch): the timing compares equal work."""
    from blinddex.algos.ppo import PPO, make_networks
    from blinddex.bench import _paper_batch, _PlainTorchPPO

    cfg = dict(normalizer_eps=1e-2, actor_hidden=[16], critic_hidden=[16], init_noise_std=1.0, gamma=0.99,
               lam=0.95, clip=0.2, entropy_coef=0.001, value_coef=1.0, lr=3e-4, desired_kl=0.015,
               schedule="fixed", num_epochs=1, num_minibatches=1, max_grad_norm=1.0)
    batch = _paper_batch(48, 5, 6, 3, torch.Generator().manual_seed(0))
    torch.manual_seed(0)
    nets = make_networks(5, 6, 3, cfg)
    ppo = PPO(nets, cfg)
    plain = _PlainTorchPPO(5, 6, 3, cfg)
    with torch.no_grad():  # copy the weights into the plain nets
        lin_a = [m for m in nets.actor.modules() if isinstance(m, torch.nn.Linear)]
        lin_c = [m for m in nets.critic.modules() if isinstance(m, torch.nn.Linear)]
        for src, dst in zip(lin_a + lin_c, [m for m in plain.actor if isinstance(m, torch.nn.Linear)]
                            + [m for m in plain.critic if isinstance(m, torch.nn.Linear)]):
            dst.weight.copy_(src.weight)
            dst.bias.copy_(src.bias)
    b1 = batch.clone()
    with torch.no_grad():
        ppo.gae(b1)
    out = ppo.loss(b1.reshape(-1))
    ours = (out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]).item()
    theirs = plain.first_loss(batch.clone())
    assert abs(ours - theirs) < 1e-4 * max(1.0, abs(ours))
