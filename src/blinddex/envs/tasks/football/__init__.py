"""Football trapping (paper: "Active Football Localization and Trapping").

A size-5 ball is placed at random in a rectangle in front of the standing robot; the robot must find it by
touch and trap it under its right foot. An episode succeeds when the right foot has touched the ball for more
than 1 s in total. Every weight, range and threshold lives in conf/task/football.yaml.

Contacts come from MuJoCo contact sensors (read one physics substep, 5 ms, before the end of a control step):
the kicking foot and the ball, the whole robot and the ball, the whole robot and the floor, each foot and the
floor. "Illegal" contacts are counted as a subtree sensor's matches minus the allowed body's matches.

The package: `scene.py` (the ball and the contact sensors, added to the robot's MjSpec), `state.py` (the
episode memory, `FootballState`), `terms.py` (observation, reward and termination terms, privileged edits),
`task.py` (the config schema and `FootballTask`).
"""

from blinddex.envs.tasks.football.scene import BALL_BODY, BALL_GEOM, BALL_JOINT
from blinddex.envs.tasks.football.state import FootballState
from blinddex.envs.tasks.football.task import BallCfg, FootballCfg, FootballTask, SpawnCfg
from blinddex.envs.tasks.football.terms import (ball_ang_vel_w, ball_pos_torso, ball_pos_w, ball_vel_w,
                                                edit_ball_pose_and_velocity, edit_termination_references,
                                                foot_ball_dist, kick_foot_point, obs_ball_drift, obs_ball_pos,
                                                obs_foot_ball_contact, obs_object_state, obs_support_foot_drift,
                                                rew_foot_above_ball, rew_foot_ball_approach, rew_foot_ball_contact,
                                                rew_foot_lift_near_ball, rew_support_foot_motion,
                                                term_ball_displacement, term_ball_force, term_illegal_ball_contact,
                                                term_support_foot_motion)

__all__ = ["BALL_BODY", "BALL_GEOM", "BALL_JOINT", "BallCfg", "FootballCfg", "FootballState", "FootballTask",
           "SpawnCfg", "ball_ang_vel_w", "ball_pos_torso", "ball_pos_w", "ball_vel_w", "edit_ball_pose_and_velocity",
           "edit_termination_references", "foot_ball_dist", "kick_foot_point", "obs_ball_drift", "obs_ball_pos",
           "obs_foot_ball_contact", "obs_object_state", "obs_support_foot_drift", "rew_foot_above_ball",
           "rew_foot_ball_approach", "rew_foot_ball_contact", "rew_foot_lift_near_ball", "rew_support_foot_motion",
           "term_ball_displacement", "term_ball_force", "term_illegal_ball_contact", "term_support_foot_motion"]
