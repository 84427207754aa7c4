"""The walking task: its config schema and `LocomotionTask` (term tables, commands, reset, metrics)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List

import torch
from omegaconf import MISSING

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.state import SimState
from blinddex.envs.task import Task, TaskCfg
from blinddex.envs.tasks.locomotion.state import LocomotionState
from blinddex.envs.tasks.locomotion.terms import (_vel_heading, edit_base_lin_vel, edit_base_orientation_and_ang_vel,
                                                  event_resample_command, obs_command, obs_feet_contact,
                                                  rew_feet_air_time, rew_track_ang_vel_z, rew_track_lin_vel_xy)


@dataclass
class CommandsCfg:
    lin_vel_x: List[float] = MISSING
    lin_vel_y: List[float] = MISSING
    ang_vel_z: List[float] = MISSING
    standing_prob: float = MISSING


@dataclass
class LocomotionCfg(TaskCfg):
    commands: CommandsCfg = field(default_factory=CommandsCfg)


class LocomotionTask(Task):
    """Velocity tracking with pushes on flat ground. Variants decide whether the actor sees the IMU and a_{t-1}."""

    name = "locomotion"
    Config = LocomotionCfg
    State = LocomotionState
    variants = ("imu_pe", "noimu_pe", "noimu_nope")
    obs_terms = {
        **mdp.PROPRIOCEPTION,
        "command": obs_command,
        "base_lin_vel": mdp.obs_base_lin_vel,
        "base_height": mdp.obs_base_height,
        "feet_contact": obs_feet_contact,
    }
    privileged_terms = ("projected_gravity", "ang_vel", "base_lin_vel", "base_height", "feet_contact")
    estimator_target_terms = ("projected_gravity", "ang_vel", "base_lin_vel")
    reward_terms = {
        "track_lin_vel_xy": rew_track_lin_vel_xy,
        "track_ang_vel_z": rew_track_ang_vel_z,
        **mdp.BALANCE_AND_SMOOTHNESS,
        "feet_air_time": rew_feet_air_time,
        "termination": mdp.rew_termination,
        "alive": mdp.rew_alive,
    }
    termination_terms = {"fall": mdp.term_fall, "body_floor_contact": mdp.term_body_floor_contact}
    event_terms = {"resample_command": event_resample_command, "push": mdp.event_push}
    metric_names = ("lin_vel_err",)
    progress_keys = {"survival": "episode/survived", "lin_vel_err": "episode/lin_vel_err"}
    plot_panels = (
        ("mean_reward", "mean reward per step"),
        ("episode/length", "episode length (steps)"),
        ("episode/survived", "survival (fraction of finished episodes)"),
        ("episode/lin_vel_err", "lin. velocity error (m/s)"),
        ("lr_mean", "learning rate (mean over minibatches)"),
        ("kl", "KL(old || new), mean over minibatches"),
    )
    figure_keys = ("episode/length", "episode/survived", "episode/lin_vel_err", "estimator/err")

    @classmethod
    def privileged_edits(cls, variant):
        edits = {"base_lin_vel": edit_base_lin_vel}
        if not {"projected_gravity", "ang_vel"} & set(variant["policy_terms"]):  # -IMU: inertial state too
            edits["base_orientation_and_ang_vel"] = edit_base_orientation_and_ang_vel
        return edits

    @classmethod
    def eval_metrics(cls, episodes):
        """`survival_pct` (episodes that reach the time-out) and `lin_vel_err` (m/s, mean over the episode)."""
        return {"survival_pct": 100.0 * float(episodes["survived"].mean()),
                "lin_vel_err": float(episodes["lin_vel_err"].mean())}

    def __init__(self, env, cfg):
        super().__init__(env, cfg)
        self.extras = {
            **mdp.joint_extras(env, cfg["soft_joint_limit"]),
            "terminated": torch.zeros(self.num_envs, dtype=torch.bool),  # written by the env at every step
        }
        self.feet = tuple(env.robot_cfg["feet"])

    # -------------------------------------------------------------------- commands and resets
    def sample_commands(self, ids: torch.Tensor) -> None:
        """Uniform velocity commands for rows `ids`; a `standing_prob` fraction of them exactly zero."""
        c = self.cfg["commands"]
        k = len(ids)
        g = self.env.generator
        cmd = torch.stack(
            [
                c["lin_vel_x"][0] + (c["lin_vel_x"][1] - c["lin_vel_x"][0]) * torch.rand(k, generator=g),
                c["lin_vel_y"][0] + (c["lin_vel_y"][1] - c["lin_vel_y"][0]) * torch.rand(k, generator=g),
                c["ang_vel_z"][0] + (c["ang_vel_z"][1] - c["ang_vel_z"][0]) * torch.rand(k, generator=g),
            ],
            dim=-1,
        )
        standing = torch.rand(k, generator=g) < float(c["standing_prob"])
        self.state.command[ids] = cmd * (~standing)[:, None]

    def reset(self, ids: torch.Tensor) -> None:
        env, init = self.env, self.cfg["init"]
        yaw = (2.0 * torch.rand(len(ids), generator=env.generator) - 1.0) * math.pi
        env.root.set_pose(ids, quat=mu.yaw_quat(yaw))
        mdp.reset_joints_and_base_velocity(env, ids, init["joint_pos_noise"], init["base_vel_noise"])
        self.state.reset(ids)  # feet on the floor, no air time
        self.sample_commands(ids)

    def post_physics(self, s: SimState) -> None:
        """Feet contact state and air time, advanced once per control step."""
        contact = torch.stack([s.contact_force[f] > 1.0 for f in self.feet], dim=-1)
        st = self.state
        touchdown = contact & ~st.feet_contact
        st.air_time += s.dt
        st.air_time_at_touchdown = st.air_time * touchdown
        st.air_time = st.air_time * (~contact)
        st.touchdown = touchdown.float()
        st.feet_contact = contact

    def step_metrics(self, s: SimState) -> dict[str, torch.Tensor]:
        return {"lin_vel_err": (s.task_state.command[:, :2] - _vel_heading(s)[:, :2]).norm(dim=-1)}
