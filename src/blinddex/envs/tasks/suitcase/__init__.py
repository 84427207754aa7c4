"""Suitcase lifting (paper: "Gentle Blind Manipulation (Suitcase)"): find a slender case on a table by touch,
feel for its recessed top handle, insert the right hand under the handle's bar and lift the case clear of the
table without tipping it over.

A table (a mocap slab whose height is drawn at every reset) stands in front of the robot; a drill case stands
on it, placed at random in a square with a random yaw; the G1's hands are flat box plates. Each environment
draws the case's size (length, height, thickness) and mass at every reset: the geoms' sizes and positions and
the body's mass and inertia (a solid box of that size) are per-simulation model fields. An episode succeeds
when the case's bottom has been held clear of the table, upright, for long enough. Weights, ranges and
thresholds live in conf/task/suitcase.yaml.

The package: `scene.py` (the table, the case, the hands' plates and the contact sensors, added to the robot's
MjSpec), `state.py` (the episode memory, `SuitcaseState`), `terms.py` (observation, reward and termination
terms, privileged edits), `task.py` (the config schema and `SuitcaseTask`), `reach.py` (whether the right hand
reaches the gap under the bar over the spawn box: for the tests and scripts/suitcase_reach.py).
"""

from blinddex.envs.tasks.suitcase.reach import (PlateFit, REACH_JOINTS, first_case_reach, gap_centre, solve_plate_pose,
                                                spawn_reach)
from blinddex.envs.tasks.suitcase.scene import (CASE_BODY, CASE_GEOMS, CASE_JOINT, HAND_ROOTS, HANDS, TABLE_BODY,
                                                add_scene, add_table_and_case, box_inertia, case_geometry,
                                                replace_hands)
from blinddex.envs.tasks.suitcase.state import SuitcaseState
from blinddex.envs.tasks.suitcase.task import CaseCfg, CaseSpawnCfg, HandCfg, SuitcaseCfg, SuitcaseTask, TableCfg
from blinddex.envs.tasks.suitcase.terms import (case_bottom_corners_w, case_in_torso, case_pos_w, case_quat_w,
                                                case_tilt_cos, edit_case_and_table, edit_termination_references,
                                                hand_frame, handle_gap_point, joint_velocity_limits, lift_height,
                                                obs_case_pos, obs_case_rot6d, obs_case_size, obs_feet_timers,
                                                obs_hand_contacts, obs_object_state, plate_under_bar, rew_case_upright,
                                                rew_hand_alignment, rew_hand_to_handle, rew_handle_contact, rew_lift,
                                                rew_lift_load, term_feet_off_ground, term_foot_slide,
                                                term_illegal_case_contact, term_illegal_table_contact,
                                                term_joint_velocity, term_suitcase_drop, term_suitcase_tilt)

__all__ = ["CASE_BODY", "CASE_GEOMS", "CASE_JOINT", "HANDS", "HAND_ROOTS", "REACH_JOINTS", "TABLE_BODY", "CaseCfg",
           "CaseSpawnCfg", "HandCfg", "PlateFit", "SuitcaseCfg", "SuitcaseState", "SuitcaseTask", "TableCfg",
           "add_scene", "add_table_and_case", "box_inertia", "case_bottom_corners_w", "case_geometry",
           "case_in_torso", "case_pos_w", "case_quat_w", "case_tilt_cos", "edit_case_and_table",
           "edit_termination_references", "first_case_reach", "gap_centre", "hand_frame", "handle_gap_point", "joint_velocity_limits",
           "lift_height", "obs_case_pos", "obs_case_rot6d", "obs_case_size", "obs_feet_timers", "obs_hand_contacts",
           "obs_object_state", "plate_under_bar", "rew_case_upright", "rew_hand_alignment", "rew_hand_to_handle", "rew_handle_contact",
           "rew_lift", "rew_lift_load", "replace_hands", "solve_plate_pose", "spawn_reach", "term_feet_off_ground", "term_foot_slide",
           "term_illegal_case_contact", "term_illegal_table_contact", "term_joint_velocity", "term_suitcase_drop",
           "term_suitcase_tilt"]
