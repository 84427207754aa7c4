"""Observation groups as data: one `ObsGroup` description builds each input the learners read.

    policy            the variant's terms, K frames (oldest first), uniform noise, + z_hat(t-1) for +SE
    critic            the same terms and K frames without noise, + the task's privileged terms (newest frame
                      only), + z_hat(t-1) for +SE: "the actor observations together with privileged state"
    teacher_policy    (DAgger) the teacher variant's actor input, built like its `policy`
    estimator_target  the task's estimator targets, newest frame, no noise

A flattened group is `[frame(t-K+1), ..., frame(t), current terms(t), z_hat(t-1)]`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import torch


@dataclass(frozen=True)
class ObsGroup:
    """What one observation group holds."""

    terms: tuple[str, ...]  # stacked over `history` frames
    history: int = 1  # K frames, the newest last
    noise: bool = False  # add the task's per-term uniform noise to every stored frame
    current_terms: tuple[str, ...] = ()  # appended once, from the newest state (privileged state)
    append_estimate: bool = False  # append the estimator's previous output z_hat(t-1) (+SE)


def layout(dims: Mapping[str, int], start: int = 0) -> dict[str, slice]:
    """Consecutive slices of terms with the given sizes, from `start`."""
    out = {}
    for name, d in dims.items():
        out[name] = slice(start, start + d)
        start += d
    return out


class ObsBuffer:
    """The state of one group in N environments: its frame history, noise scales and layout.

    `frame_fn(terms)` returns the current value of each term (N, d), computed once per state by the env.
    """

    def __init__(self, group: ObsGroup, frame_fn: Callable[[tuple[str, ...]], dict[str, torch.Tensor]],
                 noise: Mapping[str, float], estimate_dim: int, n: int):
        self.group, self.frame_fn, self.n = group, frame_fn, n
        stacked = frame_fn(group.terms)
        current = frame_fn(group.current_terms)
        self.frame_dim = sum(v.shape[-1] for v in stacked.values())
        self.noise_scale = torch.cat([torch.full((v.shape[-1],), float(noise.get(k, 0.0)) if group.noise else 0.0)
                                      for k, v in stacked.items()]) if stacked else torch.zeros(0)
        self.noisy = bool(group.noise and self.noise_scale.abs().sum() > 0)
        self.estimate_dim = estimate_dim if group.append_estimate else 0
        # where each term of the newest frame, each current term and z_hat(t-1) sit in the flattened group
        newest = (group.history - 1) * self.frame_dim
        self.layout = layout({k: v.shape[-1] for k, v in stacked.items()}, newest)
        self.layout.update(layout({k: v.shape[-1] for k, v in current.items()}, group.history * self.frame_dim))
        self.dim = group.history * self.frame_dim + sum(v.shape[-1] for v in current.values()) + self.estimate_dim
        if self.estimate_dim:
            self.layout["se_estimate"] = slice(self.dim - self.estimate_dim, self.dim)
        self.hist = torch.zeros(n, group.history, self.frame_dim)

    def _frame(self, generator: torch.Generator) -> torch.Tensor:
        parts = list(self.frame_fn(self.group.terms).values())
        frame = torch.cat(parts, -1) if parts else torch.zeros(self.n, 0)
        if self.noisy:
            u = 2.0 * torch.rand(frame.shape, generator=generator) - 1.0
            frame = frame + u * self.noise_scale
        return frame

    def fill(self, generator: torch.Generator) -> None:
        """Every history entry of every row is the current frame (the first episodes)."""
        self.hist[:] = self._frame(generator)[:, None]

    def push(self, generator: torch.Generator, rows: torch.Tensor | None = None) -> None:
        """Append the current frame (oldest dropped); reset `rows` get their current frame in every entry.

        Noise is drawn for all N rows either way (the RNG stream does not depend on which rows reset)."""
        frame = self._frame(generator)
        if rows is None:
            self.hist = torch.cat([self.hist[:, 1:], frame[:, None]], dim=1)
        else:
            self.hist[rows] = frame[rows, None].expand(-1, self.group.history, -1)

    def value(self, estimate: torch.Tensor | None) -> torch.Tensor:
        """The flattened group (N, dim): history, current terms, z_hat(t-1)."""
        parts = [self.hist.reshape(self.n, -1), *self.frame_fn(self.group.current_terms).values()]
        if self.estimate_dim:
            parts.append(estimate)
        return torch.cat(parts, -1)
