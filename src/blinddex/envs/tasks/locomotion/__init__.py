"""IMU-free walking with push recovery: velocity-command tracking on flat ground, random impulse pushes.

Terms follow the G1 velocity-task practice of Isaac Lab / mjlab; every weight and range
lives in conf/task/locomotion.yaml.

The package: `state.py` (the episode memory, `LocomotionState`), `terms.py` (observation and reward terms, the
command event, privileged edits), `task.py` (the config schema and `LocomotionTask`). Walking adds nothing to
the robot's scene.
"""

from blinddex.envs.tasks.locomotion.state import LocomotionState
from blinddex.envs.tasks.locomotion.task import CommandsCfg, LocomotionCfg, LocomotionTask
from blinddex.envs.tasks.locomotion.terms import (edit_base_lin_vel, edit_base_orientation_and_ang_vel,
                                                  event_resample_command, obs_command, obs_feet_contact,
                                                  rew_feet_air_time, rew_track_ang_vel_z, rew_track_lin_vel_xy)

__all__ = ["CommandsCfg", "LocomotionCfg", "LocomotionState", "LocomotionTask", "edit_base_lin_vel",
           "edit_base_orientation_and_ang_vel", "event_resample_command", "obs_command", "obs_feet_contact",
           "rew_feet_air_time", "rew_track_ang_vel_z", "rew_track_lin_vel_xy"]
