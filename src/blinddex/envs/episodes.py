"""Episode statistics of a batch: per-env running sums, the finished episodes collected until the next pop."""

from __future__ import annotations

from typing import Any

import torch


class EpisodeStats:
    """Per-env running sums of reward, reward terms and step metrics; finished episodes are collected, except
    those marked `cut` (cut short by `stagger_episode_ends`: their length and outcome are not the task's)."""

    def __init__(self, n: int, metric_names: tuple[str, ...], reward_names: tuple[str, ...]):
        self.n = n
        self.ret = torch.zeros(n)
        self.length = torch.zeros(n)
        self.metric_sum = {k: torch.zeros(n) for k in metric_names}
        self.term_sum = {k: torch.zeros(n) for k in reward_names}
        self._finished: list[dict[str, torch.Tensor]] = []
        self.sim_failures = 0
        self.failed_envs = torch.zeros(n, dtype=torch.bool)  # envs with a failure since the last pop
        self.cut = torch.zeros(n, dtype=torch.bool)  # the env's current episode is left out when it ends

    def update(self, reward, parts, metrics, terminated, done, failed, at_end=None) -> None:
        """One control step. `metrics` are per-step (averaged over the episode); `at_end` holds
        per-episode values of the rows finishing now (done.nonzero() order), taken as they are."""
        self.ret += reward
        self.length += 1
        for k, v in metrics.items():
            self.metric_sum[k] += v
        for k, v in parts.items():
            self.term_sum[k] += v
        self.sim_failures += int(failed.sum())
        self.failed_envs |= failed
        if done.any():
            rows = done.nonzero().squeeze(-1)
            keep = ~self.cut[rows]  # in rows' order, as at_end
            kept = rows[keep]
            if len(kept):
                self._finished.append({
                    "return": self.ret[kept].clone(),
                    "length": self.length[kept].clone(),
                    "survived": (~terminated[kept]).float(),
                    "diverged": failed[kept].float(),
                    **{k: (v[kept] / self.length[kept]).clone() for k, v in self.metric_sum.items()},
                    **{f"reward/{k}": v[kept].clone() for k, v in self.term_sum.items()},
                    **{k: v[keep] for k, v in (at_end or {}).items()},
                })
            self.cut[rows] = False
            self.ret[rows] = 0.0
            self.length[rows] = 0.0
            for v in (*self.metric_sum.values(), *self.term_sum.values()):
                v[rows] = 0.0

    def pop(self) -> dict[str, Any]:
        """{key: (episodes,) tensor} over the episodes finished since the last call, plus `sim_failures` (failed
        simulations) and `sim_failed_envs` (environments with at least one) since then."""
        if self._finished:
            out = {k: torch.cat([e[k] for e in self._finished]) for k in self._finished[0]}
        else:
            out = {}
        out["sim_failures"] = self.sim_failures
        out["sim_failed_envs"] = int(self.failed_envs.sum())
        self._finished, self.sim_failures = [], 0
        self.failed_envs.zero_()
        return out
