"""Walking's memory across an episode (`LocomotionState`): the velocity command and the feet's air time."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from blinddex.envs.state import TaskState, per_env


@dataclass
class LocomotionState(TaskState):
    """Reset with every episode (`TaskState.reset`); the reset then draws the episode's first command."""

    command: torch.Tensor = per_env(3)  # (vx, vy) in the heading frame (m/s), yaw rate (rad/s)
    feet_contact: torch.Tensor = per_env(2, dtype=torch.bool, fill=True)  # a foot on the floor (> 1 N)
    air_time: torch.Tensor = per_env(2)  # s since each foot left the floor (0 while it touches)
    air_time_at_touchdown: torch.Tensor = per_env(2)  # the air time that ended at this step's touchdown, else 0
    touchdown: torch.Tensor = per_env(2)  # 1 where a foot touched down at this step
