"""A training-only balance assist (a harness): the robot's base held upright and up, faded out by a curriculum.

`curriculum.balance_assist: {tilt_stiffness: K, height_stiffness: H, ramp_iterations: [start, full]}` (null =
off). Each control step, during training, the base (pelvis) gets an external torque and vertical force (world
frame, held over the step's physics substeps)

    tau = s K (z_b x e_z  -  DAMPING_S omega_xy)
    f_z = max(0, s H ((h0 - z)  -  DAMPING_S v_z))  while z < h0, else 0

with z_b the base's up axis, e_z the world's, omega_xy the base's angular velocity without its vertical part, z and
v_z the base's height and vertical speed, h0 the standing height (`robot.default_pose.base_height`), and s the
assist's strength now: 1 before iteration `start`, falling linearly to 0 at `full`, and 0 outside training
(evaluation and rendering always run the unassisted robot). |z_b x e_z| = sin(tilt): the torque rights the base
about the horizontal axis of its tilt; yaw is left free, and so is the base's horizontal position (the robot can
shift its weight onto one foot). The force only pushes up, and only below standing height: a harness, not a lift
(at the default stance the pelvis settles ~2 cm lower, at ~0.74 m, where it carries ~50 N, ~15 % of the weight).

For scale: the G1 weighs ~35 kg (~340 N); tipping it about its feet takes m g h sin(theta) ~ 240 sin(theta) N m.
Measured on a raised-leg pose held by its PD targets (16 envs, 2026-12-22; tests/test_curriculum.py checks the
first and the last): alone it falls within 0.5-0.7 s; with K = 300 N m/rad it stays upright but sinks and falls
within ~1 s; with H = 3000 N/m too (340 N, the whole weight, at 0.11 m below standing) it stays up. The torque and
force are held for the 0.02 s control step: a stiffness or damping much larger than these (K 600 with this damping;
damping 0.1 s at K 300) makes the held base oscillate and throws the robot over.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from blinddex.envs import math_utils as mu
from blinddex.envs.events import parse_ramp, ramp_scale
from blinddex.errors import ConfigError

if TYPE_CHECKING:
    from blinddex.envs.core import BlindDexEnv

WHERE = "curriculum.balance_assist"
DAMPING_S = 0.02  # s: the damping per unit stiffness (0.1 s at K = 300 already oscillates; see above)


KEYS = ("tilt_stiffness", "height_stiffness", "ramp_iterations")


def parse_balance_assist(entry) -> tuple[float, float, tuple[int, int]] | None:
    """`curriculum.balance_assist` as (K N m/rad, H N/m, (start, full)), or None when off; one ConfigError for
    anything else."""
    if entry is None:
        return None
    if not isinstance(entry, dict) or set(entry) != set(KEYS):
        raise ConfigError(f"{WHERE} must be {{tilt_stiffness: ..., height_stiffness: ..., ramp_iterations: "
                          f"[start, full]}} or null, got {entry!r}")
    gains = []
    for key, unit in (("tilt_stiffness", "N m/rad"), ("height_stiffness", "N/m")):
        v = entry[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= float(v) < float("inf"):
            raise ConfigError(f"{WHERE}.{key} must be a stiffness >= 0 ({unit}; null for the whole entry switches "
                              f"the assist off), got {v!r}")
        gains.append(float(v))
    if entry["ramp_iterations"] is None:
        raise ConfigError(f"{WHERE}.ramp_iterations must be [start, full], got null (to switch the assist off, "
                          f"set {WHERE}=null)")
    return gains[0], gains[1], parse_ramp(entry["ramp_iterations"], f"{WHERE}.ramp_iterations")


class BalanceAssist:
    """The assist of one environment: `set_iteration` sets its strength, `apply` writes its torque and force
    (every row) into the base's applied wrench (`xfrc_applied`) before a control step's physics."""

    def __init__(self, env: "BlindDexEnv", parsed: tuple[float, float, tuple[int, int]]):
        self.tilt_stiffness, self.height_stiffness, self.ramp = parsed
        self.env = env
        self.body = int(env.robot.base_body)
        self.height = float(env.robot_cfg["default_pose"]["base_height"])
        self._xfrc = env.sim.view("xfrc_applied")  # live (N, nbody, 6): force, torque (world frame)
        self.strength = 0.0

    def set_iteration(self, iteration: int | None) -> None:
        """1 before the ramp, falling linearly to 0 at its end; 0 outside training (`iteration` None)."""
        self.strength = 1.0 - ramp_scale(self.ramp, iteration)

    def wrench(self, qpos: torch.Tensor, qvel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The world-frame torque (N, 3) and vertical force (N,) for base states `qpos` (N, 7: position, quat w
        first) and `qvel` (N, 6: linear world, angular body velocity), at the current strength."""
        quat, z, vz = qpos[:, 3:7], qpos[:, 2], qvel[:, 2]
        ez = torch.tensor([0.0, 0.0, 1.0], dtype=qpos.dtype).expand(len(qpos), 3)
        up = mu.quat_rotate(quat, ez)
        omega = mu.quat_rotate(quat, qvel[:, 3:6])
        omega_xy = omega - omega[:, 2:3] * ez
        torque = self.strength * self.tilt_stiffness * (torch.cross(up, ez, dim=-1) - DAMPING_S * omega_xy)
        below = z < self.height
        force = self.strength * self.height_stiffness * torch.where(
            below, (self.height - z) - DAMPING_S * vz, torch.zeros_like(z)).clamp_min(0.0)
        return torque, force

    def apply(self) -> None:
        """Write this step's wrench (zero once the strength is 0: nothing is left behind)."""
        if self.strength > 0.0:
            torque, force = self.wrench(self.env.root.qpos(), self.env.root.qvel())
            self._xfrc[:, self.body, 3:6] = torque
            self._xfrc[:, self.body, 2] = force
        else:
            self._xfrc[:, self.body, 2:6] = 0.0

    def curriculum(self) -> dict[str, float]:
        return {"balance_assist": self.strength}
