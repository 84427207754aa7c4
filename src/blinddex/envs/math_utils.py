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


# ---------------------------------------------------------------------------- rotations
def rotation_6d(q_rel: torch.Tensor) -> torch.Tensor:
    """The continuous 6-D rotation representation (Zhou et al. 2019): the first two columns of the rotation
    matrix of the unit quaternion (w, x, y, z), as (x-column, y-column), (N, 6)."""
    ex = torch.zeros(q_rel.shape[0], 3, dtype=q_rel.dtype)
    ey = torch.zeros_like(ex)
    ex[:, 0] = 1.0
    ey[:, 1] = 1.0
    return torch.cat([quat_rotate(q_rel, ex), quat_rotate(q_rel, ey)], dim=-1)


def matrix_from_6d(r6: torch.Tensor) -> torch.Tensor:
    """The rotation matrix (N, 3, 3) nearest a (possibly unnormalized) 6-D estimate: Gram-Schmidt on its two
    columns, the third their cross product (Zhou et al. 2019)."""
    a, b = r6[:, :3], r6[:, 3:6]
    x = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    b = b - (x * b).sum(-1, keepdim=True) * x
    y = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    return torch.stack([x, y, torch.cross(x, y, dim=-1)], dim=-1)


def rotation_angle_deg(r6_a: torch.Tensor, r6_b: torch.Tensor) -> torch.Tensor:
    """The angle (degrees, (N,)) of the rotation between two 6-D orientations (the geodesic distance)."""
    ra, rb = matrix_from_6d(r6_a), matrix_from_6d(r6_b)
    cos = ((ra.transpose(1, 2) @ rb).diagonal(dim1=1, dim2=2).sum(-1) - 1.0) / 2.0
    return torch.rad2deg(torch.arccos(cos.clamp(-1.0, 1.0)))


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product a * b of quaternions (N, 4)."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                        aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], dim=-1)


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """The conjugate (the inverse of a unit quaternion), (N, 4)."""
    return q * torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def quat_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) (columns: the body axes in the world)."""
    eye = torch.eye(3, dtype=q.dtype).expand(q.shape[0], 3, 3)
    return torch.stack([quat_rotate(q, eye[:, :, i]) for i in range(3)], dim=-1)
