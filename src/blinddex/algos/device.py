"""Where the learning runs: `device: auto | cpu | cuda | cuda:N`.

The physics always runs on MuJoCo's CPU threads. On `cuda` the networks, their optimizers, GAE, the
minibatches and the state estimator live on the GPU; TorchRL's Collector moves each step's observations to
the GPU for the policy (`policy_device`), the actions back to the simulation (`env_device` = CPU), and stores
the rollout on the GPU (`storing_device`), so the update never copies the batch again. Evaluation, rendering
and export restore a checkpoint on the CPU whatever device trained it.

`auto` is the first CUDA GPU when PyTorch sees one, the CPU otherwise.
"""

from __future__ import annotations

import torch

from blinddex.errors import ConfigError

DEVICES = ("auto", "cpu", "cuda", "cuda:N")


def resolve_device(name: str, require_present: bool = True) -> tuple[torch.device, str]:
    """(the torch device, why) for the configured `name`; a ConfigError if it is malformed or (with
    `require_present`) absent here. A cluster's login node checks the name only: the job checks the GPU."""
    name = str(name)
    if not require_present and (name in ("auto", "cpu", "cuda") or (name.startswith("cuda:") and name[5:].isdigit())):
        return torch.device("cpu" if name == "auto" else name), "not checked on this machine"
    if name == "auto":
        if torch.cuda.is_available():
            return torch.device("cuda:0"), f"auto: CUDA GPU {torch.cuda.get_device_name(0)}"
        return torch.device("cpu"), "auto: PyTorch sees no CUDA GPU"
    if name == "cpu":
        return torch.device("cpu"), "as configured"
    if name == "cuda" or (name.startswith("cuda:") and name[5:].isdigit()):
        index = int(name[5:]) if ":" in name else 0
        if not torch.cuda.is_available():
            raise ConfigError(f"device={name}: PyTorch sees no CUDA GPU on this machine (torch {torch.__version__}, "
                              f"CUDA build {torch.version.cuda or 'none'}); use device=cpu or device=auto")
        if index >= torch.cuda.device_count():
            raise ConfigError(f"device={name}: this machine has {torch.cuda.device_count()} CUDA GPU(s) "
                              f"(cuda:0 .. cuda:{torch.cuda.device_count() - 1})")
        return torch.device("cuda", index), f"as configured ({torch.cuda.get_device_name(index)})"
    raise ConfigError(f"device={name} is not allowed: one of {', '.join(DEVICES)}")


def collector_devices(device: torch.device) -> dict[str, torch.device]:
    """The Collector's device arguments: none on the CPU (everything stays where the env puts it); on a GPU the
    policy and the stored rollout there, the simulation on the CPU."""
    if device.type == "cpu":
        return {}
    return {"env_device": torch.device("cpu"), "policy_device": device, "storing_device": device}


def rng_state(device: torch.device) -> dict[str, torch.Tensor]:
    """The random state that the device's sampling consumes (CUDA's generator; nothing extra on the CPU)."""
    if device.type == "cuda":
        return {"cuda": torch.cuda.get_rng_state(device)}
    return {}


def set_rng_state(state: dict[str, torch.Tensor], device: torch.device) -> None:
    """Restore what `rng_state` saved, when the run resumes on the same kind of device."""
    if device.type == "cuda" and "cuda" in state:
        torch.cuda.set_rng_state(state["cuda"], device)
