"""The one minibatch iterator of every learner (PPO, DAgger, the estimator)."""

from __future__ import annotations

from typing import Iterator

import torch
from tensordict import TensorDictBase


def minibatches(data: TensorDictBase, num_epochs: int, num_minibatches: int,
                generator: torch.Generator | None = None) -> Iterator[TensorDictBase]:
    """`num_epochs` passes over a flat batch in `num_minibatches` equal minibatches (a remainder of fewer than
    `num_minibatches` samples is left out). One permutation serves every epoch, as in RSL-RL."""
    n = data.shape[0]
    size = n // int(num_minibatches)
    perm = torch.randperm(n, generator=generator)  # drawn on the CPU: the same permutation on every device
    if data.device is not None and data.device.type != "cpu":
        perm = perm.to(data.device)
    for _ in range(int(num_epochs)):
        for i in range(int(num_minibatches)):
            yield data[perm[i * size : (i + 1) * size]]
