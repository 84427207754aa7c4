"""Walking's observation and reward terms, its command event and its privileged-state edits: pure functions of
the batch state (`SimState`; the task's memory is `state.task_state`, a `LocomotionState`)."""

from __future__ import annotations

import torch

from blinddex.envs import math_utils as mu
from blinddex.envs.state import SimState


# ---------------------------------------------------------------------------- observation terms
def obs_command(s: SimState) -> torch.Tensor:
    """Velocity command (vx, vy in the heading frame, yaw rate), (N, 3): the user's input, not a sensor."""
    return s.task_state.command


def obs_feet_contact(s: SimState) -> torch.Tensor:
    """1 where a foot touches the floor (privileged), (N, 2)."""
    return s.task_state.feet_contact.float()


# ---------------------------------------------------------------------------- privileged-state edits
def edit_base_lin_vel(env) -> None:
    """Add a linear velocity to the pelvis (privileged for every walking variant)."""
    env.root.add_velocity(lin=torch.tensor([0.7, -0.4, 0.3]))


def edit_base_orientation_and_ang_vel(env) -> None:
    """Tilt and turn the pelvis and change its angular velocity (what the IMU measures)."""
    quat = torch.tensor([0.9, 0.3, -0.2, 0.24], dtype=torch.float64)
    env.root.set_pose(quat=quat / quat.norm())
    env.root.add_velocity(ang=torch.tensor([0.5, -1.0, 0.8]))


# ---------------------------------------------------------------------------- events
def event_resample_command(env, ids: torch.Tensor) -> None:
    """Draw new velocity commands for rows `ids` (from `commands`)."""
    env.task.sample_commands(ids)


# ---------------------------------------------------------------------------- reward terms
def _vel_heading(s: SimState) -> torch.Tensor:
    return mu.heading_frame_velocity(s.base_quat, s.base_lin_vel_w)


def rew_track_lin_vel_xy(s: SimState, std: float) -> torch.Tensor:
    """exp(-|v_cmd,xy - v_xy|^2 / std^2), velocity in the heading frame."""
    return mu.exp_tracking(mu.l2(s.task_state.command[:, :2] - _vel_heading(s)[:, :2]), std)


def rew_track_ang_vel_z(s: SimState, std: float) -> torch.Tensor:
    """exp(-(w_cmd - w_z)^2 / std^2), yaw rate about the world z axis."""
    wz = mu.quat_rotate(s.base_quat, s.base_ang_vel_b)[:, 2]
    return mu.exp_tracking((s.task_state.command[:, 2] - wz) ** 2, std)


def rew_feet_air_time(s: SimState, threshold: float) -> torch.Tensor:
    """At each touchdown, (air time - threshold) summed over feet; only while a motion is commanded."""
    st = s.task_state
    moving = st.command.norm(dim=-1) > 0.1
    return torch.sum((st.air_time_at_touchdown - threshold) * st.touchdown, dim=-1) * moving
