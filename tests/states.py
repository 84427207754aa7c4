"""Constructed batch states for term tests: a standing robot unless told otherwise."""

from __future__ import annotations

import math

import torch

from blinddex.envs import math_utils as mu
from blinddex.envs.state import SimState


def quat_axis_angle(axis, angle):
    axis = torch.tensor(axis, dtype=torch.float32)
    axis = axis / axis.norm()
    return torch.cat([torch.tensor([math.cos(angle / 2)]), math.sin(angle / 2) * axis])[None]


def make_state(n=1, nbody=32, nq=36, nv=35, **kw) -> SimState:
    """A SimState of n standing robots (identity bodies at the origin); keyword arguments replace fields."""
    z3, z29 = torch.zeros(n, 3), torch.zeros(n, 29)
    quat = kw.pop("base_quat", torch.tensor([[1.0, 0, 0, 0]]).repeat(n, 1))
    lin_w = kw.pop("base_lin_vel_w", z3.clone())
    ang_b = kw.pop("base_ang_vel_b", z3.clone())
    extras = {"terminated": torch.zeros(n, dtype=torch.bool)}
    extras.update(kw.pop("extras", {}))
    body_quat = torch.zeros(n, nbody, 4)
    body_quat[..., 0] = 1.0
    s = SimState(
        base_pos=torch.tensor([[0.0, 0.0, 0.76]]).repeat(n, 1), base_quat=quat, base_lin_vel_w=lin_w,
        base_lin_vel_b=mu.quat_rotate_inverse(quat, lin_w), base_ang_vel_b=ang_b,
        projected_gravity=mu.projected_gravity(quat), q=z29.clone(), qd=z29.clone(), q_rel=z29.clone(),
        qd_prev=z29.clone(), torque=z29.clone(), action=z29.clone(), prev_action=z29.clone(), contact_force={},
        contact_count={}, body_pos=torch.zeros(n, nbody, 3), body_quat=body_quat, qpos=torch.zeros(n, nq),
        qvel=torch.zeros(n, nv), step=torch.zeros(n, dtype=torch.long), dt=0.02, extras=extras,
    )
    for key, value in kw.items():
        setattr(s, key, value)
    return s


def walking_state(n: int, **fields):
    """A walking task's memory (`LocomotionState`) of n envs, its allocation fills with `fields` replaced."""
    from blinddex.envs.tasks.locomotion import LocomotionState

    st = LocomotionState.allocate(n)
    for key, value in fields.items():
        setattr(st, key, value)
    return st
