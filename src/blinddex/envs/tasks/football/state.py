"""Football's memory across an episode (`FootballState`): what its terms read besides the simulator's state."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from blinddex.envs.object_task import ObjectTaskState
from blinddex.envs.state import NAN, per_env


@dataclass
class FootballState(ObjectTaskState):
    """Reset with every episode (`TaskState.reset`); the ball's spawn point and the support foot's start are then
    recorded by the task's `place` and `after_reset`."""

    foot_ball_contact: torch.Tensor = per_env(dtype=torch.bool, fill=False)  # the kicking foot touches the ball
    contact_time: torch.Tensor = per_env()  # s of kicking-foot-ball contact this episode
    first_contact_s: torch.Tensor = per_env(fill=NAN)  # episode time of the first kicking-foot-ball contact
    ball_spawn_xy: torch.Tensor = per_env(2)  # where the ball was placed (world, m)
    support_foot_start_xy: torch.Tensor = per_env(2)  # where the support foot started (world, m)
    support_foot_prev_xy: torch.Tensor = per_env(2)  # the support foot one control step earlier
    support_foot_speed_sq: torch.Tensor = per_env()  # its horizontal speed squared (m^2/s^2)
    foot_ball_dist: torch.Tensor = per_env()  # kicking sole centre to ball centre, horizontal (m), this step
    foot_ball_dist_prev: torch.Tensor = per_env()  # the same one control step earlier (at reset: the start's)
