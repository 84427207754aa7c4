"""Resets that start with one leg raised: the reverse curricula of `curriculum.start_on_object` (football: the
right sole over the ball; skateboard: the right sole over the deck of a board placed under it).

`RaisedLeg` draws the pose (hip pitch, knee and hip roll offsets to q_default; the ankle pitch takes
-(hip_pitch + knee), so the sole stays level in pitch), writes it into the reset rows and keeps it for the env,
whose PD targets and previous action hold it until the policy's first action (`Task.held_pose`). Its ranges are
checked when the task is built, against the joint limits around q_default. `parse_share` reads the share's
schedule, `{share: s, ramp_iterations: [start, full]}` (`events.fading` evaluates it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, List

import torch
from omegaconf import MISSING

from blinddex.envs.events import parse_ramped
from blinddex.errors import ConfigError


@dataclass
class RaisedLegCfg:
    hip_pitch: List[float] = MISSING  # rad added to the raised leg's q_default, uniform
    knee: List[float] = MISSING
    hip_roll: List[float] = MISSING


def parse_share(entry) -> tuple[float, tuple[int, int]] | None:
    """`curriculum.start_on_object`: (share, [start, full]) or None."""
    return parse_ramped(entry, "curriculum.start_on_object", "share", lambda v: 0.0 <= v <= 1.0,
                        "a number in [0, 1]", "reverse curriculum")


class RaisedLeg:
    """One leg's raised start pose: drawn from `cfg` (a RaisedLegCfg mapping, named `where` in errors) for the
    `side` ("left" / "right") leg of `env`, written into reset rows by `raise_rows` and handed once to the env by
    `take`."""

    def __init__(self, env, side: str, cfg: Any, where: str):
        self.env, self.cfg, self.where = env, cfg, where
        names = env.robot.joint_names
        self.joints = tuple(names.index(f"{side}_{j}_joint") for j in ("hip_pitch", "knee", "ankle_pitch", "hip_roll"))
        self._held: tuple[torch.Tensor, torch.Tensor] | None = None
        self._check()

    def _check(self) -> None:
        """Each range [lo, hi] with lo <= hi, and the pose within the joint limits (the ankle pitch's
        -(hip_pitch + knee) is what can leave them); one error naming the bound to change."""
        c = self.cfg
        for key in ("hip_pitch", "knee", "hip_roll"):
            if len(c[key]) != 2:
                raise ConfigError(f"{self.where}.{key} must be [lo, hi], got {list(c[key])}")
            lo, hi = (float(v) for v in c[key])
            if lo > hi:
                raise ConfigError(f"{self.where}.{key} must be [lo, hi] with lo <= hi, got {list(c[key])}")
        hip, knee, ankle, roll = self.joints
        qd, lower, upper = self.env.q_default, self.env.joint_lower, self.env.joint_upper
        (h0, h1), (k0, k1), (r0, r1) = ((float(v) for v in c[k]) for k in ("hip_pitch", "knee", "hip_roll"))
        extremes = {"hip_pitch": (h0, h1, hip), "knee": (k0, k1, knee), "hip_roll": (r0, r1, roll),
                    "ankle pitch -(hip_pitch + knee)": (-(h1 + k1), -(h0 + k0), ankle)}
        for name, (lo, hi, j) in extremes.items():
            if float(qd[j]) + lo < float(lower[j]) or float(qd[j]) + hi > float(upper[j]):
                limits = f"[{float(lower[j]) - float(qd[j]):.3f}, {float(upper[j]) - float(qd[j]):.3f}]"
                raise ConfigError(f"{self.where}: the {name} offsets [{lo:.3f}, {hi:.3f}] take the joint outside "
                                  f"its limits {limits} around q_default; narrow hip_pitch / knee / hip_roll")

    def raise_rows(self, rows: torch.Tensor, uniform: Callable[[int, Any], torch.Tensor]) -> None:
        """Rows `rows` (already standing with joint noise): the leg raised in a drawn pose (`uniform(k, [lo, hi])`
        draws on the env's reset generator), the rows forwarded so that their body poses are the raised ones, and
        the rows' whole start pose kept for `take`."""
        c, k = self.cfg, len(rows)
        hip, knee, ankle, roll = self.joints
        q = self.env.joint_positions(rows)
        dh, dk = uniform(k, c["hip_pitch"]).float(), uniform(k, c["knee"]).float()
        qd = self.env.q_default
        q[:, hip], q[:, knee] = qd[hip] + dh, qd[knee] + dk
        q[:, ankle] = qd[ankle] - (dh + dk)
        q[:, roll] = qd[roll] + uniform(k, c["hip_roll"]).float()
        self.env.set_joint_positions(rows, q)  # within the limits: `_check`
        self.env.sim.forward(rows.numpy())
        self._held = (rows, q)

    def raise_share(self, ids: torch.Tensor, share: float,
                    uniform: Callable[[int, Any], torch.Tensor]) -> torch.Tensor | None:
        """A reset of rows `ids`: with `share` > 0 each row starts raised with that probability (drawn on the env's
        reset generator) and those rows are raised (`raise_rows`); returns their mask over `ids`, None when none
        is (nothing is then held)."""
        self._held = None
        if share <= 0.0:
            return None
        on = torch.rand(len(ids), generator=self.env.generator) < share
        if not on.any():
            return None
        self.raise_rows(ids[on], uniform)
        return on

    def take(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The rows raised in this reset and their start pose, once (a later reset that raises none targets
        q_default)."""
        held, self._held = self._held, None
        return held
