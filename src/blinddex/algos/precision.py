"""Mixed precision for the network passes: `train.precision: auto | fp32 | bf16`.

Under bf16 only the MLPs' matrix products run in bfloat16 (`torch.autocast`; their outputs are cast back to
fp32): the actor's mean, the critic's value, the estimator's prediction, the DAgger student. Everything around
them stays fp32 — the observation normalizers and their statistics, the action std, log-probabilities,
ratios, the analytic KL, GAE advantages and value targets, every loss, the parameters and the optimizer
state (autocast casts the fp32 weights on the fly, so Adam updates fp32 master weights).

`auto` chooses bf16 where the device has native bf16 matrix units — a CPU with AMX (`amx_bf16`) or
AVX-512 BF16 (`avx512_bf16`), a CUDA GPU that supports bf16 — and fp32 elsewhere.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import torch
from torch import nn
from torchrl.modules import MLP

PRECISIONS = ("auto", "fp32", "bf16")


class AutocastMLP(MLP):
    """TorchRL's MLP whose forward pass may run under bf16 autocast (`autocast_dtype`); same parameters and
    state-dict keys as MLP, so checkpoints load whatever precision trained them."""

    autocast_dtype: torch.dtype | None = None

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        if self.autocast_dtype is None:
            return super().forward(*inputs)
        with torch.autocast(device_type=inputs[0].device.type, dtype=self.autocast_dtype):
            out = super().forward(*inputs)
        return out.float()


def cpu_bf16_flags() -> list[str]:
    """The CPU's native bf16 matrix features (from /proc/cpuinfo; empty where it is not readable)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return []
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), [])
    return [f for f in ("amx_bf16", "avx512_bf16") if f in flags]


def resolve_precision(name: str, device: str = "cpu") -> tuple[str, str]:
    """(`fp32` or `bf16`, why) for the configured `name` on `device`."""
    if name not in PRECISIONS:
        from blinddex.errors import ConfigError

        raise ConfigError(f"train.precision={name!r} is not allowed: one of {', '.join(PRECISIONS)}")
    if name != "auto":
        return name, "as configured"
    if device.startswith("cuda"):
        if torch.cuda.is_available() and torch.cuda.is_bf16_supported():
            return "bf16", f"auto: {torch.cuda.get_device_name()} supports bf16"
        return "fp32", "auto: this GPU has no bf16 support"
    flags = cpu_bf16_flags()
    if flags:
        return "bf16", f"auto: the CPU has native bf16 matrix units ({', '.join(flags)})"
    return "fp32", "auto: the CPU has no native bf16 matrix units (amx_bf16 / avx512_bf16)"


def apply_precision(modules: Iterable[nn.Module], precision: str) -> None:
    """Set every AutocastMLP inside `modules` to run in `precision` (`fp32` or `bf16`)."""
    dtype = torch.bfloat16 if precision == "bf16" else None
    for module in modules:
        for m in module.modules():
            if isinstance(m, AutocastMLP):
                m.autocast_dtype = dtype
