"""Math helpers for term functions: quaternion rotations, tracking kernels, norms and limit violations.

Quaternions are MuJoCo's (w, x, y, z). Every function maps batched tensors (N, ...) to tensors (N, ...).
"""

from __future__ import annotations

import torch


def quat_rotate_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate world vectors v (N, 3) into the frame of unit quaternions q (N, 4): R(q)^T v."""
    w, xyz = q[:, :1], q[:, 1:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v - w * t + torch.cross(xyz, t, dim=-1)


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate body vectors v (N, 3) into the world: R(q) v."""
    w, xyz = q[:, :1], q[:, 1:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)


def yaw_of_quat(q: torch.Tensor) -> torch.Tensor:
    """Heading angle (rotation about world z) of quaternions (N, 4) -> (N,)."""
    w, x, y, z = q.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quat(yaw: torch.Tensor) -> torch.Tensor:
    """Quaternions (N, 4) of pure rotations by `yaw` about z."""
    half = 0.5 * yaw
    zeros = torch.zeros_like(half)
    return torch.stack([torch.cos(half), zeros, zeros, torch.sin(half)], dim=-1)


def projected_gravity(q: torch.Tensor) -> torch.Tensor:
    """Unit gravity direction (0, 0, -1) expressed in the body frame (N, 3): what an IMU's accelerometer
    direction estimate reports at rest."""
    g = torch.zeros(q.shape[0], 3, dtype=q.dtype, device=q.device)
    g[:, 2] = -1.0
    return quat_rotate_inverse(q, g)


def heading_frame_velocity(q: torch.Tensor, v_world: torch.Tensor) -> torch.Tensor:
    """World velocity (N, 3) expressed in the yaw-only (heading) frame of q: the frame commands live in."""
    return quat_rotate_inverse(yaw_quat(yaw_of_quat(q)), v_world)


def exp_tracking(error_sq: torch.Tensor, std: float) -> torch.Tensor:
    """exp(-error^2 / std^2): 1 at perfect tracking, -> 0 far from it."""
    return torch.exp(-error_sq / (std * std))


def l2(x: torch.Tensor) -> torch.Tensor:
    """Sum of squares over the last dimension."""
    return torch.sum(x * x, dim=-1)


def soft_limit_violation(q: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor) -> torch.Tensor:
    """Sum over joints of how far q lies outside [lower, upper] (0 inside)."""
    return torch.sum((lower - q).clamp_min(0.0) + (q - upper).clamp_min(0.0), dim=-1)
