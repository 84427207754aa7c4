"""device: auto | cpu | cuda — where the learner runs (the physics stays on MuJoCo's CPU threads).

This machine has no GPU: what is tested here is the resolution, the refusals, the Collector's device
arguments, and that everything the update draws at random is drawn on the CPU so that a run's minibatches do
not depend on the device. The CUDA path itself runs only where a GPU is lent (see the README's How fast).
"""

from __future__ import annotations

import pytest
import torch
from conftest import assert_clean_error, call
from tensordict import TensorDict

from blinddex.algos import device as D
from blinddex.algos.minibatch import minibatches
from blinddex.errors import ConfigError


def test_auto_and_cpu_resolve_here_and_a_missing_gpu_is_refused(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert D.resolve_device("auto") == (torch.device("cpu"), "auto: PyTorch sees no CUDA GPU")
    assert D.resolve_device("cpu")[0] == torch.device("cpu")
    for name in ("cuda", "cuda:1"):
        with pytest.raises(ConfigError, match=f"device={name}: PyTorch sees no CUDA GPU"):
            D.resolve_device(name)
    for name in ("gpu", "cuda:x", "CPU", ""):
        with pytest.raises(ConfigError, match="is not allowed: one of auto, cpu, cuda, cuda:N"):
            D.resolve_device(name)


def test_gpu_index_is_checked_against_the_gpus_present(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda i=0: f"GPU{i}")
    assert D.resolve_device("cuda") == (torch.device("cuda", 0), "as configured (GPU0)")
    assert D.resolve_device("cuda:1")[0] == torch.device("cuda", 1)
    assert D.resolve_device("auto") == (torch.device("cuda:0"), "auto: CUDA GPU GPU0")
    with pytest.raises(ConfigError, match=r"has 2 CUDA GPU\(s\)"):
        D.resolve_device("cuda:2")


def test_collector_devices_keep_the_physics_on_the_cpu():
    assert D.collector_devices(torch.device("cpu")) == {}  # the CPU path is the Collector's default
    gpu = torch.device("cuda", 0)
    assert D.collector_devices(gpu) == {"env_device": torch.device("cpu"), "policy_device": gpu,
                                        "storing_device": gpu}
    assert D.rng_state(torch.device("cpu")) == {}


def test_minibatch_permutation_is_drawn_on_the_cpu_generator():
    """The same generator state gives the same minibatches whatever the batch's device: the permutation is a
    CPU draw (moved to the batch's device only for indexing)."""
    data = TensorDict({"x": torch.arange(12.0)}, batch_size=[12])
    gen = torch.Generator().manual_seed(3)
    state = gen.get_state()
    first = [mb["x"].tolist() for mb in minibatches(data, 2, 3, gen)]
    expected = torch.randperm(12, generator=torch.Generator().manual_seed(3)).float()
    assert first[0] == expected[:4].tolist() and first[3] == first[0]  # one permutation serves every epoch
    gen.set_state(state)
    assert [mb["x"].tolist() for mb in minibatches(data, 2, 3, gen)] == first


def test_cuda_run_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    if torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    proc = call("blinddex.train", "scale=smoke", "logger=none", "device=cuda", f"runs_root={tmp_path}/runs",
                cwd=tmp_path)
    assert_clean_error(proc, "device=cuda: PyTorch sees no CUDA GPU", "device=cpu")
    assert not (tmp_path / "runs").exists()
