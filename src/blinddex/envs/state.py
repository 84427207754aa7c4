"""SimState: the batch state every term function reads (refreshed after each control step and reset).

This module imports nothing from the rest of blinddex, so term functions, tasks and tests can all use it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch


@dataclass
class SimState:
    """float32 tensors of the current batch state, refreshed after every control step (and reset)."""

    base_pos: torch.Tensor  # (N, 3) world
    base_quat: torch.Tensor  # (N, 4) world, (w, x, y, z)
    base_lin_vel_w: torch.Tensor  # (N, 3) world
    base_lin_vel_b: torch.Tensor  # (N, 3) pelvis frame
    base_ang_vel_b: torch.Tensor  # (N, 3) pelvis frame = the pelvis IMU's gyro
    projected_gravity: torch.Tensor  # (N, 3) pelvis frame
    q: torch.Tensor  # (N, 29) joint positions
    qd: torch.Tensor  # (N, 29) joint velocities
    q_rel: torch.Tensor  # (N, 29) q - q_default
    qd_prev: torch.Tensor  # (N, 29) joint velocities one control step earlier
    torque: torch.Tensor  # (N, 29) actuator forces of the last physics substep
    action: torch.Tensor  # (N, 29) a_t, the action just applied
    prev_action: torch.Tensor  # (N, 29) a_{t-1}
    contact_force: dict[str, torch.Tensor]  # contact sensor name -> (N,) |net contact force| (last substep)
    contact_count: dict[str, torch.Tensor]  # contact sensor name -> (N,) number of matched contacts (last substep)
    body_pos: torch.Tensor  # (N, nbody, 3) world positions of the body frames (current)
    body_quat: torch.Tensor  # (N, nbody, 4) world orientations of the body frames (current)
    qpos: torch.Tensor  # (N, nq) the whole position state (objects' free joints included)
    qvel: torch.Tensor  # (N, nv)
    step: torch.Tensor  # (N,) control steps since the episode started
    dt: float  # control period (s)
    extras: dict[str, torch.Tensor] = field(default_factory=dict)  # task-owned state (commands, ...)
