"""IMU-free walking with push recovery: velocity-command tracking on flat ground, random impulse pushes.

Terms follow the G1 velocity-task practice of Isaac Lab / mjlab; every weight and range
lives in conf/task/locomotion.yaml.
"""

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


@dataclass
class CommandsCfg:
    lin_vel_x: List[float] = MISSING
    lin_vel_y: List[float] = MISSING
    ang_vel_z: List[float] = MISSING
    standing_prob: float = MISSING


@dataclass
class LocomotionCfg(TaskCfg):
    commands: CommandsCfg = field(default_factory=CommandsCfg)


# ---------------------------------------------------------------------------- observation terms
def obs_command(s: SimState) -> torch.Tensor:
    """Velocity command (vx, vy in the heading frame, yaw rate), (N, 3): the user's input, not a sensor."""
    return s.extras["command"]


def obs_feet_contact(s: SimState) -> torch.Tensor:
    """1 where a foot touches the floor (privileged), (N, 2)."""
    return s.extras["feet_contact"].float()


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
    return mu.exp_tracking(mu.l2(s.extras["command"][:, :2] - _vel_heading(s)[:, :2]), std)


def rew_track_ang_vel_z(s: SimState, std: float) -> torch.Tensor:
    """exp(-(w_cmd - w_z)^2 / std^2), yaw rate about the world z axis."""
    wz = mu.quat_rotate(s.base_quat, s.base_ang_vel_b)[:, 2]
    return mu.exp_tracking((s.extras["command"][:, 2] - wz) ** 2, std)


def rew_feet_air_time(s: SimState, threshold: float) -> torch.Tensor:
    """At each touchdown, (air time - threshold) summed over feet; only while a motion is commanded."""
    moving = s.extras["command"].norm(dim=-1) > 0.1
    return torch.sum((s.extras["air_time_at_touchdown"] - threshold) * s.extras["touchdown"], dim=-1) * moving


class LocomotionTask(Task):
    """Velocity tracking with pushes on flat ground. Variants decide whether the actor sees the IMU and a_{t-1}."""

    name = "locomotion"
    Config = LocomotionCfg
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
        n = self.num_envs
        self.extras = {
            "command": torch.zeros(n, 3),
            **mdp.joint_extras(env, cfg["soft_joint_limit"]),
            "feet_contact": torch.zeros(n, 2, dtype=torch.bool),
            "air_time": torch.zeros(n, 2),
            "air_time_at_touchdown": torch.zeros(n, 2),
            "touchdown": torch.zeros(n, 2),
            "terminated": torch.zeros(n, dtype=torch.bool),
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
        self.extras["command"][ids] = cmd * (~standing)[:, None]

    def reset(self, ids: torch.Tensor) -> None:
        env, init = self.env, self.cfg["init"]
        yaw = (2.0 * torch.rand(len(ids), generator=env.generator) - 1.0) * math.pi
        env.root.set_pose(ids, quat=mu.yaw_quat(yaw))
        mdp.reset_joints_and_base_velocity(env, ids, init["joint_pos_noise"], init["base_vel_noise"])
        self.sample_commands(ids)
        for key in ("air_time", "air_time_at_touchdown", "touchdown"):
            self.extras[key][ids] = 0.0
        self.extras["feet_contact"][ids] = True

    def post_physics(self, s: SimState) -> None:
        """Feet contact state and air time, advanced once per control step."""
        contact = torch.stack([s.contact_force[f] > 1.0 for f in self.feet], dim=-1)
        ex = self.extras
        touchdown = contact & ~ex["feet_contact"]
        ex["air_time"] += s.dt
        ex["air_time_at_touchdown"] = ex["air_time"] * touchdown
        ex["air_time"] = ex["air_time"] * (~contact)
        ex["touchdown"] = touchdown.float()
        ex["feet_contact"] = contact

    def step_metrics(self, s: SimState) -> dict[str, torch.Tensor]:
        return {"lin_vel_err": (s.extras["command"][:, :2] - _vel_heading(s)[:, :2]).norm(dim=-1)}
