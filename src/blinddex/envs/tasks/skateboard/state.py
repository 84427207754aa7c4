"""Skateboard's memory across an episode (`SkateboardState`): what its terms read besides the simulator's state."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from blinddex.envs.object_task import ObjectTaskState
from blinddex.envs.state import per_env


@dataclass
class SkateboardState(ObjectTaskState):
    """Reset with every episode (`TaskState.reset`); the board's spawn point is then recorded by the task's
    `place`, the rest by `post_physics` at every control step."""

    feet_on_deck: torch.Tensor = per_env(2, dtype=torch.bool, fill=False)  # each foot touches the deck (last step)
    feet_on_floor: torch.Tensor = per_env(2, dtype=torch.bool, fill=False)  # each foot touches the floor
    mount_run: torch.Tensor = per_env()  # s with both feet on the deck, continuing
    mount_time: torch.Tensor = per_env()  # the longest such run this episode (s)
    flight_s: torch.Tensor = per_env()  # s with neither foot on the floor nor on the board, continuing
    # the soles' centres in the board's frame, last step (read only where a foot was on the deck then)
    soles_in_board: torch.Tensor = per_env(2, 3)
    deck_slip: torch.Tensor = per_env()  # m/s, the faster sole's slide over the deck since the last step
    board_spawn_xy: torch.Tensor = per_env(2)  # where the board was placed (world, m)
