"""Suitcase's memory across an episode (`SuitcaseState`): what its terms read besides the simulator's state."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from blinddex.envs.object_task import ObjectTaskState
from blinddex.envs.state import NAN, per_env


@dataclass
class SuitcaseState(ObjectTaskState):
    """Reset with every episode (`TaskState.reset`); the table's height and the case's resting height are then
    recorded by the task's `place`, the feet's positions by `after_reset`. The case's size is drawn by the
    task's `randomize`, which runs before the reset, so the reset keeps it."""

    # extents along the case's x (thickness), y (length), z (height) (m), drawn at every reset
    case_size: torch.Tensor = per_env(3, reset=False)
    case_mass: torch.Tensor = per_env(reset=False)  # kg, drawn at every reset with the size
    table_top: torch.Tensor = per_env()  # the table top's height above the floor (m), drawn at every reset
    case_rest_z: torch.Tensor = per_env()  # the case centre's height as placed, upright on the table (m)
    tipped_now: torch.Tensor = per_env(dtype=torch.bool, fill=False)  # tilted past `tip_deg` at this step
    tipped: torch.Tensor = per_env(dtype=torch.bool, fill=False)  # tilted past `tip_deg` at any step so far
    lift_run: torch.Tensor = per_env()  # s the case has been held clear without a break, continuing
    lift_time: torch.Tensor = per_env()  # the longest such unbroken time this episode (s)
    max_lift: torch.Tensor = per_env()  # the highest lift (`lift_height`, m) this episode
    first_handle_s: torch.Tensor = per_env(fill=NAN)  # episode time of the right plate's first touch of the bar
    under_bar_s: torch.Tensor = per_env()  # s the right plate has touched the bar from below (`plate_under_bar`)
    feet_prev_xy: torch.Tensor = per_env(2, 2)  # the feet's horizontal positions one control step earlier
    feet_on_floor: torch.Tensor = per_env(2, dtype=torch.bool, fill=False)  # each foot on the floor, last step
    foot_slide_speed: torch.Tensor = per_env()  # the faster foot's slide over the floor (m/s) at this step
    airborne_s: torch.Tensor = per_env()  # s with neither foot on the floor, continuing
