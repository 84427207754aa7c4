"""train.precision: bf16 autocast of the MLP passes only; everything the PPO update computes around them is fp32."""

from __future__ import annotations

import json

import pytest
import torch
import yaml
from conftest import TINY, assert_clean_error, call, fake_batch
from torchrl.modules import MLP

from blinddex.algos import precision as P
from blinddex.algos.ppo import PPO, make_networks, mlp
from blinddex.errors import ConfigError


def test_bf16_mlp_keeps_fp32_parameters_outputs_and_gradients():
    torch.manual_seed(0)
    net = mlp(16, 4, [64, 64])
    ref = MLP(in_features=16, out_features=4, num_cells=[64, 64], activation_class=torch.nn.ELU)
    assert list(net.state_dict()) == list(ref.state_dict())  # checkpoints load whatever precision trained them
    x = torch.randn(256, 16)
    y32 = net(x)
    P.apply_precision([net], "bf16")
    y16 = net(x)
    assert y16.dtype == torch.float32 and all(p.dtype == torch.float32 for p in net.parameters())
    assert not torch.equal(y16, y32)  # it really ran in bf16 ...
    assert (y16 - y32).abs().max() < 0.02 * y32.abs().max()  # ... with bf16's ~3 significant digits
    y16.square().mean().backward()
    assert all(p.grad.dtype == torch.float32 for p in net.parameters())
    P.apply_precision([net], "fp32")
    assert torch.equal(net(x), y32)


def test_ppo_update_under_bf16_matches_fp32_and_keeps_the_statistics_fp32():
    def update(prec):
        torch.manual_seed(0)
        nets = make_networks(3, 4, 2, TINY)
        P.apply_precision([nets.actor, nets.critic], prec)
        ppo = PPO(nets, TINY)
        batch = fake_batch(nets, n=256, seed=1)
        stats = ppo.update(batch, generator=torch.Generator().manual_seed(2))
        return nets, ppo, batch, stats

    nets32, ppo32, b32, s32 = update("fp32")
    nets16, ppo16, b16, s16 = update("bf16")
    for key in ("advantage", "value_target", "state_value"):  # GAE in fp32 from the fp32 critic output
        assert b16[key].dtype == torch.float32
    assert torch.allclose(b16["advantage"], b32["advantage"], atol=0.05)
    for key in ("loss_objective", "loss_critic", "kl"):
        assert s16[key] == pytest.approx(s32[key], rel=0.05, abs=1e-3), key
    assert nets16.actor_norm.mean.dtype == torch.float32  # normalizer statistics
    for state in ppo16.optimizer.state.values():  # Adam's moments of fp32 master weights
        assert state["exp_avg"].dtype == torch.float32
    w16 = torch.cat([p.detach().flatten() for p in nets16.actor.parameters()])
    w32 = torch.cat([p.detach().flatten() for p in nets32.actor.parameters()])
    assert (w16 - w32).abs().max() < 5e-3  # the same update, to bf16 rounding


def test_auto_picks_bf16_only_with_native_units(monkeypatch):
    monkeypatch.setattr(P, "cpu_bf16_flags", lambda: ["amx_bf16"])
    assert P.resolve_precision("auto")[0] == "bf16"
    monkeypatch.setattr(P, "cpu_bf16_flags", lambda: [])
    prec, why = P.resolve_precision("auto")
    assert prec == "fp32" and "no native bf16" in why
    assert P.resolve_precision("bf16") == ("bf16", "as configured")
    with pytest.raises(ConfigError, match="train.precision='fp8'"):
        P.resolve_precision("fp8")


@pytest.mark.parametrize("prec", ["fp32", "bf16"])
def test_smoke_training_in_each_precision_records_it(tmp_path, prec):
    proc = call("blinddex.train", "scale=smoke", "device=cpu", "logger=none", f"train.precision={prec}",
                "train.iterations=1", "eval.episodes=2", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    run_dir = tmp_path / "locomotion" / "imu_pe" / "seed0"
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert cfg["train"]["precision"] == prec and cfg["train"]["precision_resolved"] == prec
    assert cfg["device"] == "cpu" and cfg["device_resolved"] == "cpu"
    assert f"network precision {prec}" in (run_dir / "train.log").read_text()
    assert "learner device cpu" in (run_dir / "train.log").read_text()
    assert json.loads((run_dir / "eval.json").read_text())["episodes"] == 2


def test_unknown_precision_is_one_line(tmp_path):
    proc = call("blinddex.train", "scale=smoke", "logger=none", "train.precision=fp8", cwd=tmp_path)
    assert_clean_error(proc, "train.precision=fp8", "auto, fp32, bf16")
