"""IMU-free walking with push recovery: velocity-command tracking on flat ground, random impulse pushes.

Terms follow the G1 velocity-task practice of Isaac Lab / mjlab (REFERENCE.md §6); every weight and range
lives in conf/task/locomotion.yaml.
"""

from __future__ import annotations

import math

import torch

from blinddex.envs import mdp
from blinddex.envs.base import SimState
from blinddex.envs.task import Task, register
from blinddex.envs.terms import (  # noqa: F401  (shared terms; the walking-specific ones follow)
    BALANCE_AND_SMOOTHNESS,
    PROPRIOCEPTION,
    joint_extras,
    reset_joints_and_base_velocity,
    obs_projected_gravity,
    obs_ang_vel,
    obs_q_rel,
    obs_qd,
    obs_last_action,
    obs_base_lin_vel,
    obs_base_height,
    rew_lin_vel_z,
    rew_ang_vel_xy,
    rew_flat_orientation,
    rew_joint_torques,
    rew_joint_acc,
    rew_action_rate,
    rew_joint_pos_limits,
    rew_upper_body_deviation,
    rew_termination,
    rew_alive,
)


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
    v = env.robot.base_qvel_adr
    env._qvel[:, v : v + 3] += torch.tensor([0.7, -0.4, 0.3], dtype=torch.float64)


def edit_base_orientation_and_ang_vel(env) -> None:
    """Tilt and turn the pelvis and change its angular velocity (what the IMU measures)."""
    b, v = env.robot.base_qpos_adr, env.robot.base_qvel_adr
    quat = torch.tensor([0.9, 0.3, -0.2, 0.24], dtype=torch.float64)
    env._qpos[:, b + 3 : b + 7] = quat / quat.norm()
    env._qvel[:, v + 3 : v + 6] += torch.tensor([0.5, -1.0, 0.8], dtype=torch.float64)


# ---------------------------------------------------------------------------- reward terms
def _vel_heading(s: SimState) -> torch.Tensor:
    return mdp.heading_frame_velocity(s.base_quat, s.base_lin_vel_w)


def rew_track_lin_vel_xy(s: SimState, std: float) -> torch.Tensor:
    """exp(-|v_cmd,xy - v_xy|^2 / std^2), velocity in the heading frame."""
    return mdp.exp_tracking(mdp.l2(s.extras["command"][:, :2] - _vel_heading(s)[:, :2]), std)


def rew_track_ang_vel_z(s: SimState, std: float) -> torch.Tensor:
    """exp(-(w_cmd - w_z)^2 / std^2), yaw rate about the world z axis."""
    wz = mdp.quat_rotate(s.base_quat, s.base_ang_vel_b)[:, 2]
    return mdp.exp_tracking((s.extras["command"][:, 2] - wz) ** 2, std)


def rew_feet_air_time(s: SimState, threshold: float) -> torch.Tensor:
    """At each touchdown, (air time - threshold) summed over feet; only while a motion is commanded."""
    moving = s.extras["command"].norm(dim=-1) > 0.1
    return torch.sum((s.extras["air_time_at_touchdown"] - threshold) * s.extras["touchdown"], dim=-1) * moving


@register
class LocomotionTask(Task):
    """Velocity tracking with pushes on flat ground. Variants decide whether the actor sees the IMU and a_{t-1}."""

    name = "locomotion"
    variants = ("imu_pe", "noimu_pe", "noimu_nope")
    obs_terms = {
        **PROPRIOCEPTION,
        "command": obs_command,
        "base_lin_vel": obs_base_lin_vel,
        "base_height": obs_base_height,
        "feet_contact": obs_feet_contact,
    }
    privileged_terms = ("projected_gravity", "ang_vel", "base_lin_vel", "base_height", "feet_contact")
    estimator_target_terms = ("projected_gravity", "ang_vel", "base_lin_vel")
    reward_terms = {
        "track_lin_vel_xy": rew_track_lin_vel_xy,
        "track_ang_vel_z": rew_track_ang_vel_z,
        **BALANCE_AND_SMOOTHNESS,
        "feet_air_time": rew_feet_air_time,
        "termination": rew_termination,
        "alive": rew_alive,
    }
    metric_names = ("lin_vel_err",)

    @classmethod
    def privileged_edits(cls, variant):
        edits = {"base_lin_vel": edit_base_lin_vel}
        if not {"projected_gravity", "ang_vel"} & set(variant["policy_terms"]):  # -IMU: inertial state too
            edits["base_orientation_and_ang_vel"] = edit_base_orientation_and_ang_vel
        return edits

    def __init__(self, env, cfg):
        super().__init__(env, cfg)
        n = self.num_envs
        self.extras = {
            "command": torch.zeros(n, 3),
            **joint_extras(env, cfg["soft_joint_limit"]),
            "feet_contact": torch.zeros(n, 2, dtype=torch.bool),
            "air_time": torch.zeros(n, 2),
            "air_time_at_touchdown": torch.zeros(n, 2),
            "touchdown": torch.zeros(n, 2),
            "terminated": torch.zeros(n, dtype=torch.bool),
        }
        self.push_timer = torch.zeros(n)
        self.feet = tuple(env.robot_cfg["feet"])
        self.fall_bodies = tuple(env.robot_cfg["fall_bodies"])

    # -------------------------------------------------------------------- events
    def _sample_commands(self, ids: torch.Tensor) -> None:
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

    def _sample_push_interval(self, k: int) -> torch.Tensor:
        lo, hi = self.cfg["push"]["interval_s"]
        return lo + (hi - lo) * torch.rand(k, generator=self.env.generator)

    def reset(self, ids: torch.Tensor) -> None:
        env, init = self.env, self.cfg["init"]
        k, g = len(ids), env.generator
        b = env.robot.base_qpos_adr
        yaw = (2.0 * torch.rand(k, generator=g) - 1.0) * math.pi
        env._qpos[ids, b + 3 : b + 7] = mdp.yaw_quat(yaw).double()
        reset_joints_and_base_velocity(env, ids, init["joint_pos_noise"], init["base_vel_noise"])
        self._sample_commands(ids)
        self.push_timer[ids] = self._sample_push_interval(k)
        for key in ("air_time", "air_time_at_touchdown", "touchdown"):
            self.extras[key][ids] = 0.0
        self.extras["feet_contact"][ids] = True

    def pre_physics(self, action: torch.Tensor) -> None:
        env = self.env
        resample = (env._step_count > 0) & (env._step_count % int(round(self.cfg["commands"]["resample_s"] / env.dt)) == 0)
        if resample.any():
            self._sample_commands(resample.nonzero().squeeze(-1))
        push = self.cfg["push"]
        if push["enabled"]:
            self.push_timer -= env.dt
            due = (self.push_timer <= 0.0).nonzero().squeeze(-1)
            if len(due):
                v = env.robot.base_qvel_adr
                kick = (2.0 * torch.rand(len(due), 2, generator=env.generator) - 1.0) * float(push["max_vel_xy"])
                env._qvel[due, v : v + 2] += kick.double()
                self.push_timer[due] = self._sample_push_interval(len(due))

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

    # -------------------------------------------------------------------- terminations and metrics
    def terminations(self, s: SimState) -> torch.Tensor:
        t = self.cfg["termination"]
        tilted = s.projected_gravity[:, 2] > -math.cos(math.radians(float(t["max_tilt_deg"])))
        low = s.base_pos[:, 2] < float(t["min_base_height"])
        body_contact = torch.stack([s.contact_force[b] > 1.0 for b in self.fall_bodies], -1).any(-1)
        return tilted | low | body_contact

    def step_metrics(self, s: SimState) -> dict[str, torch.Tensor]:
        return {"lin_vel_err": (s.extras["command"][:, :2] - _vel_heading(s)[:, :2]).norm(dim=-1)}
