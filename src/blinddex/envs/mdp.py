"""Term functions shared by the tasks: proprioceptive observations, balance / smoothness penalties, the fall
termination, the push event and the standing reset.

Observation, reward and termination terms are pure functions of the batch state, `(SimState, **params) -> (N, d)`
or `(N,)`; events and resets write through the env's state API, `(env, ids, **params)`.
"""

from __future__ import annotations

import math
import re
from typing import TYPE_CHECKING, Any, Mapping

import torch

from blinddex.envs import math_utils as mu
from blinddex.envs.state import SimState
from blinddex.errors import ConfigError

if TYPE_CHECKING:  # task.py imports this module; the marker type is for annotations only
    from blinddex.envs.task import Marker


# ---------------------------------------------------------------------------- proprioceptive observations
def obs_projected_gravity(s: SimState) -> torch.Tensor:
    """Gravity direction in the pelvis (IMU) frame, (N, 3)."""
    return s.projected_gravity

def obs_ang_vel(s: SimState) -> torch.Tensor:
    """Pelvis IMU angular velocity (rad/s), (N, 3)."""
    return s.base_ang_vel_b

def obs_q_rel(s: SimState) -> torch.Tensor:
    """Joint encoder positions relative to the default pose, (N, 29)."""
    return s.q_rel

def obs_qd(s: SimState) -> torch.Tensor:
    """Joint encoder velocities, (N, 29)."""
    return s.qd

def obs_last_action(s: SimState) -> torch.Tensor:
    """The action applied in the last control step (a_{t-1} for the next decision), (N, 29)."""
    return s.action

def obs_base_lin_vel(s: SimState) -> torch.Tensor:
    """Pelvis linear velocity in the pelvis frame (privileged), (N, 3)."""
    return s.base_lin_vel_b

def obs_episode_time(s: SimState) -> torch.Tensor:
    """Time since the episode started (s), (N, 1): what time-based terminations read (privileged: critic only)."""
    return (s.step.float() * s.dt)[:, None]


def obs_base_height(s: SimState) -> torch.Tensor:
    """Pelvis height above the floor (privileged), (N, 1)."""
    return s.base_pos[:, 2:3]


# ---------------------------------------------------------------------------- balance and smoothness penalties
def rew_lin_vel_z(s: SimState) -> torch.Tensor:
    """Squared vertical pelvis velocity."""
    return s.base_lin_vel_w[:, 2] ** 2

def rew_ang_vel_xy(s: SimState) -> torch.Tensor:
    """Squared roll and pitch rates."""
    return mu.l2(s.base_ang_vel_b[:, :2])

def rew_flat_orientation(s: SimState) -> torch.Tensor:
    """Squared horizontal components of projected gravity (0 when upright)."""
    return mu.l2(s.projected_gravity[:, :2])

def rew_joint_torques(s: SimState) -> torch.Tensor:
    """Sum of squared actuator torques (Nm^2)."""
    return mu.l2(s.torque)

def rew_joint_acc(s: SimState) -> torch.Tensor:
    """Sum of squared joint accelerations over the control step ((rad/s^2)^2)."""
    return mu.l2((s.qd - s.qd_prev) / s.dt)

def rew_action_rate(s: SimState) -> torch.Tensor:
    """Sum of squared action changes |a_t - a_{t-1}|^2."""
    return mu.l2(s.action - s.prev_action)

def rew_joint_pos_limits(s: SimState) -> torch.Tensor:
    """Total violation (rad) of the soft joint limits."""
    return mu.soft_limit_violation(s.q, s.extras["soft_lower"], s.extras["soft_upper"])

def rew_upper_body_deviation(s: SimState) -> torch.Tensor:
    """Sum of |q - q_default| over the waist and arm joints."""
    return torch.sum(s.q_rel.abs() * s.extras["upper_body_mask"], dim=-1)

def rew_termination(s: SimState) -> torch.Tensor:
    """1 on the step an episode ends by failure (a fall), else 0."""
    return s.extras["terminated"].float()

def rew_alive(s: SimState) -> torch.Tensor:
    """1 per step alive."""
    return torch.ones_like(s.base_pos[:, 0])


def rew_joint_pose(s: SimState, std: float, pose: Mapping[str, float]) -> torch.Tensor:
    """A pose prior (optional, `task.rewards.joint_pose={weight: W, std: S, pose: {joint: offset}}`, object
    tasks): exp(-sum_j (q_j - q_default_j - offset_j)^2 / S^2) over the named joints (offsets in rad from the
    default pose), in [0, 1]: pulls those joints toward a pose that the action's scale puts several action units
    from 0 (a raised leg, an arm reaching forward), which the initial exploration noise rarely reaches. Usually
    faded out during training (`fade_iterations`: docs/training.md, the levers table). The joints' indices and
    offsets are cached in `s.extras` (the task's extras), once per pose."""
    key = ("joint_pose", tuple(pose.items()))
    cached = s.extras.get(key)
    if cached is None:
        names = s.extras["joint_names"]
        cached = (torch.tensor([names.index(j) for j in pose]),
                  torch.tensor([float(v) for v in pose.values()], dtype=s.q_rel.dtype))
        s.extras[key] = cached
    idx, target = cached
    return torch.exp(-((s.q_rel[:, idx] - target) ** 2).sum(dim=-1) / float(std) ** 2)


def check_joint_pose(entry: Mapping[str, Any] | None, joint_names: tuple[str, ...]) -> None:
    """`task.rewards.joint_pose`: std > 0 and a non-empty pose of known joints (one error naming the joints)."""
    if entry is None:
        return
    pose, std = entry.get("pose"), entry.get("std")
    if not isinstance(pose, Mapping) or not pose:
        raise ConfigError(f"task.rewards.joint_pose.pose must map joint names to offsets (rad) from the default "
                          f"pose, got {pose!r}")
    unknown = [j for j in pose if j not in joint_names]
    if unknown:
        raise ConfigError(f"task.rewards.joint_pose.pose names no joint {', '.join(map(repr, unknown))}; joints: "
                          f"{', '.join(joint_names)}")
    for j, v in pose.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"task.rewards.joint_pose.pose.{j} must be an offset in rad, got {v!r}")
    if isinstance(std, bool) or not isinstance(std, (int, float)) or not std > 0.0:
        raise ConfigError(f"task.rewards.joint_pose.std must be a number > 0 (rad), got {std!r}")


# ---------------------------------------------------------------------------- distance kernels and reward staging
def kernel_gaussian(d: torch.Tensor, std: float) -> torch.Tensor:
    """exp(-d^2 / std^2) of a distance d >= 0: 1 at d = 0, flat near it, ~0 beyond 2 std (a wide std reaches
    further, at the price of a weaker slope near the target)."""
    return mu.exp_tracking(d * d, std)


def kernel_linear(d: torch.Tensor, std: float) -> torch.Tensor:
    """1 - tanh(d / std) of a distance d >= 0: 1 at d = 0, slope -1 / std there and still 1 - tanh(2) = 0.036
    at 2 std, so it pulls from far and sharpens at the target (mjlab's and Isaac Lab's reach kernel)."""
    return 1.0 - torch.tanh(d / float(std))


DISTANCE_KERNELS = {"gaussian": kernel_gaussian, "linear": kernel_linear}


def distance_kernel(d: torch.Tensor, std: float, kernel: str = "gaussian") -> torch.Tensor:
    """A distance term's reward: `kernel` ("gaussian" exp(-d^2 / std^2), the tasks' default, or "linear"
    1 - tanh(d / std)) of the distance d (N,), in [0, 1]; an unknown kernel is one error naming the kernels."""
    if kernel not in DISTANCE_KERNELS:
        raise ConfigError(f"kernel={kernel!r} is not a distance kernel; kernels: {', '.join(DISTANCE_KERNELS)}")
    return DISTANCE_KERNELS[kernel](d, std)


def staged_reward(reach: torch.Tensor, lift: torch.Tensor) -> torch.Tensor:
    """reach x (1 + lift): the lift stage pays only as much as the reach stage is done (Isaac Lab's and mjlab's
    lift tasks); with both in [0, 1] the total is in [0, 2], reach alone at most 1."""
    return reach * (1.0 + lift)


# the observation terms every task provides (a variant picks among them) and the shared penalties
PROPRIOCEPTION = {
    "projected_gravity": obs_projected_gravity,
    "ang_vel": obs_ang_vel,
    "q_rel": obs_q_rel,
    "qd": obs_qd,
    "last_action": obs_last_action,
}
BALANCE_AND_SMOOTHNESS = {
    "lin_vel_z": rew_lin_vel_z,
    "ang_vel_xy": rew_ang_vel_xy,
    "flat_orientation": rew_flat_orientation,
    "joint_torques": rew_joint_torques,
    "joint_acc": rew_joint_acc,
    "action_rate": rew_action_rate,
    "joint_pos_limits": rew_joint_pos_limits,
    "upper_body_deviation": rew_upper_body_deviation,
}
UPPER_BODY = re.compile(r"(waist|.*shoulder|.*elbow|.*wrist)")


def joint_extras(env, soft_joint_limit: float) -> dict[str, torch.Tensor]:
    """What the shared penalties read: the soft joint limits (the central fraction of each range) and the
    waist / arm mask; the joint names (the pose prior's)."""
    lo, hi = env.joint_lower, env.joint_upper
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * float(soft_joint_limit)
    upper = torch.tensor([bool(UPPER_BODY.match(j)) for j in env.robot.joint_names])
    return {"soft_lower": mid - half, "soft_upper": mid + half, "upper_body_mask": upper.float(),
            "joint_names": tuple(env.robot.joint_names)}


# ---------------------------------------------------------------------------- objects in the torso frame
def object_pos_w(s: SimState, name: str) -> torch.Tensor:
    """World position (N, 3) of the free object whose qpos address the task keeps as extras[f"{name}_qpos_adr"]."""
    a = s.extras[f"{name}_qpos_adr"]
    return s.qpos[:, a : a + 3]


def object_quat_w(s: SimState, name: str) -> torch.Tensor:
    """World orientation (N, 4), normalized, of that free object."""
    a = s.extras[f"{name}_qpos_adr"] + 3
    q = s.qpos[:, a : a + 4]
    return q / q.norm(dim=-1, keepdim=True)


def torso_pose(s: SimState) -> tuple[torch.Tensor, torch.Tensor]:
    """(position (N, 3), orientation (N, 4)) of the body extras["torso_body"] (the estimators' frame)."""
    b = s.extras["torso_body"]
    return s.body_pos[:, b], s.body_quat[:, b]


def object_in_torso(s: SimState, name: str) -> tuple[torch.Tensor, torch.Tensor]:
    """(position (N, 3) m, orientation (N, 4)) of that free object relative to the torso, in the torso frame."""
    pos, quat = torso_pose(s)
    rel = mu.quat_rotate_inverse(quat, object_pos_w(s, name).float() - pos)
    return rel, mu.quat_mul(mu.quat_conj(quat), object_quat_w(s, name).float())


def torso_frame_box(s: SimState, pos_t: torch.Tensor, rot6d_t: torch.Tensor, half) -> Marker:
    """A box marker (half-sizes `half`) at a pose estimated in the torso frame (position, 6-D rotation),
    brought to the world."""
    from blinddex.envs.task import Marker

    pos, quat = torso_pose(s)
    centre = pos + mu.quat_rotate(quat, pos_t)
    return Marker("box", centre, mu.quat_matrix(quat) @ mu.matrix_from_6d(rot6d_t), tuple(half))


# ---------------------------------------------------------------------------- terminations
def term_fall(s: SimState, max_tilt_deg: float, min_base_height: float) -> torch.Tensor:
    """The pelvis tilted more than `max_tilt_deg` from upright, or lower than `min_base_height` (m)."""
    tilted = s.projected_gravity[:, 2] > -math.cos(math.radians(float(max_tilt_deg)))
    return tilted | (s.base_pos[:, 2] < float(min_base_height))


def term_body_floor_contact(s: SimState, bodies: list[str], min_force: float) -> torch.Tensor:
    """Any of `bodies` (robot.fall_bodies, which carry floor contact sensors) presses on the floor (N)."""
    return torch.stack([s.contact_force[b] > float(min_force) for b in bodies], -1).any(-1)


# ---------------------------------------------------------------------------- events and resets
def event_push(env, ids: torch.Tensor, max_vel_xy: float, scale: float = 1.0) -> None:
    """Impulse push: add a uniform [-m, m] change to the pelvis's horizontal velocity (m/s) of rows `ids`,
    m = scale x max_vel_xy (`scale` < 1 while a curriculum ramps the pushes in)."""
    kick = (2.0 * torch.rand(len(ids), 2, generator=env.generator) - 1.0) * (float(max_vel_xy) * float(scale))
    env.root.add_velocity(ids, lin_xy=kick)


def reset_joints_and_base_velocity(env, ids: torch.Tensor, joint_noise: float, base_vel_noise: float) -> None:
    """Rows `ids`: joints at q_default plus uniform noise (within the limits), base velocity uniform noise."""
    k, g = len(ids), env.generator
    jitter = (2.0 * torch.rand(k, env.robot.nu, generator=g) - 1.0) * float(joint_noise)
    env.set_joint_positions(ids, (env.q_default + jitter).clamp(env.joint_lower, env.joint_upper))
    vel = (2.0 * torch.rand(k, 6, generator=g) - 1.0) * float(base_vel_noise)
    env.root.set_velocity(ids, lin=vel[:, :3], ang=vel[:, 3:])
