"""Skateboard mounting (paper: "Blind Skateboard Mounting"): find a randomly placed board by feel and step onto it.

The board is placed in front of the standing robot (centre in a 0.2 m x 0.5 m rectangle, yaw within ±22.5°);
the robot must mount it with both feet over the bolts. An episode succeeds when both feet stay on the deck
together for 2 s. Weights, ranges and thresholds live in conf/task/skateboard.yaml.

The package: `scene.py` (the board, written with `mujoco.MjSpec` — deck, trucks with lean-to-steer, passive
wheels, every mass and its source — and the contact sensors, added to the robot's MjSpec), `state.py` (the
episode memory, `SkateboardState`), `terms.py` (observation, reward and termination terms, privileged edits),
`task.py` (the config schema and `SkateboardTask`). The 6-D rotation helpers (`rotation_6d`, `matrix_from_6d`,
`rotation_angle_deg`) and `obs_feet_contact` are re-exported from `math_utils` and `object_task`.
"""

from blinddex.envs.math_utils import matrix_from_6d, rotation_6d, rotation_angle_deg
from blinddex.envs.object_task import obs_feet_contact
from blinddex.envs.tasks.skateboard.scene import (BOARD_BODY, BOARD_HINGES, BOARD_JOINT, TRUCKS, BoardCfg, add_board,
                                                  add_board_and_sensors, steer_coefficients, steer_of_tilt)
from blinddex.envs.tasks.skateboard.state import SkateboardState
from blinddex.envs.tasks.skateboard.task import (BoardRandomCfg, BoardSpawnCfg, BoardTaskCfg, SkateboardCfg,
                                                 SkateboardTask)
from blinddex.envs.tasks.skateboard.terms import (board_in_torso, board_pos_w, board_quat_w, bolt_points,
                                                  edit_board_pose_and_velocity, edit_termination_references,
                                                  obs_board_drift, obs_board_pos, obs_board_rot6d, obs_feet_on_deck,
                                                  obs_object_state, obs_touch_state, rew_deck_level,
                                                  rew_feet_on_bolts, rew_feet_on_deck, rew_torso_over_board,
                                                  term_board_displacement, term_board_force, term_board_slip,
                                                  term_board_tilt, term_contact_timing, term_foot_lift,
                                                  term_illegal_board_contact)

__all__ = ["BOARD_BODY", "BOARD_HINGES", "BOARD_JOINT", "TRUCKS", "BoardCfg", "BoardRandomCfg", "BoardSpawnCfg",
           "BoardTaskCfg", "SkateboardCfg", "SkateboardState", "SkateboardTask", "add_board", "add_board_and_sensors",
           "board_in_torso", "board_pos_w", "board_quat_w", "bolt_points", "edit_board_pose_and_velocity",
           "edit_termination_references", "matrix_from_6d", "obs_board_drift", "obs_board_pos", "obs_board_rot6d",
           "obs_feet_contact", "obs_feet_on_deck", "obs_object_state", "obs_touch_state", "rew_deck_level",
           "rew_feet_on_bolts", "rew_feet_on_deck", "rew_torso_over_board", "rotation_6d", "rotation_angle_deg",
           "steer_coefficients", "steer_of_tilt", "term_board_displacement", "term_board_force", "term_board_slip",
           "term_board_tilt", "term_contact_timing", "term_foot_lift", "term_illegal_board_contact"]
