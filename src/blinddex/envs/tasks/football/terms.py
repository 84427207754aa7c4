"""Football's observation, reward and termination terms and its privileged-state edits: pure functions of the
batch state (`SimState`; the task's memory is `state.task_state`, a `FootballState`).

Contacts come from MuJoCo contact sensors (read one physics substep, 5 ms, before the end of a control step):
the kicking foot and the ball, the whole robot and the ball, the whole robot and the floor, each foot and the
floor. "Illegal" contacts are counted as a subtree sensor's matches minus the allowed body's matches.
"""

from __future__ import annotations

import torch

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.object_task import body_point
from blinddex.envs.state import SimState
from blinddex.errors import ConfigError


# ---------------------------------------------------------------------------- ball state
def ball_pos_w(s: SimState) -> torch.Tensor:
    """Ball centre in the world, (N, 3) (from the ball's free joint: always current)."""
    a = s.extras["ball_qpos_adr"]
    return s.qpos[:, a : a + 3]


def ball_vel_w(s: SimState) -> torch.Tensor:
    """Ball linear velocity in the world, (N, 3)."""
    a = s.extras["ball_qvel_adr"]
    return s.qvel[:, a : a + 3]


def ball_ang_vel_w(s: SimState) -> torch.Tensor:
    """Ball angular velocity in the world, (N, 3) (a free joint's qvel holds it in the ball's frame)."""
    a, q = s.extras["ball_qvel_adr"], s.extras["ball_qpos_adr"] + 3
    quat = s.qpos[:, q : q + 4]
    return mu.quat_rotate(quat / quat.norm(dim=-1, keepdim=True), s.qvel[:, a + 3 : a + 6])


_torso = mdp.torso_pose


def ball_pos_torso(s: SimState) -> torch.Tensor:
    """Ball centre relative to the torso, in the torso frame (m), (N, 3): the estimator's target."""
    pos, quat = _torso(s)
    return mu.quat_rotate_inverse(quat, ball_pos_w(s) - pos)


def kick_foot_point(s: SimState) -> torch.Tensor:
    """Centre of the kicking foot's sole in the world, (N, 3)."""
    return body_point(s, s.extras["kick_foot_body"], s.extras["sole_offset"])


# ---------------------------------------------------------------------------- observation terms
def obs_object_state(s: SimState) -> torch.Tensor:
    """Ball position and linear velocity in the torso frame (privileged), (N, 6)."""
    _, quat = _torso(s)
    return torch.cat([ball_pos_torso(s), mu.quat_rotate_inverse(quat, ball_vel_w(s))], dim=-1)


def obs_ball_pos(s: SimState) -> torch.Tensor:
    """Ball position in the torso frame (m), (N, 3)."""
    return ball_pos_torso(s)


def obs_foot_ball_contact(s: SimState) -> torch.Tensor:
    """1 while the kicking foot touches the ball (privileged), (N, 1)."""
    return s.task_state.foot_ball_contact.float()[:, None]


def obs_support_foot_drift(s: SimState) -> torch.Tensor:
    """The support foot's horizontal displacement from where it started (m, world frame), (N, 2): what the
    support-foot termination reads (privileged: critic only)."""
    return s.body_pos[:, s.extras["support_foot_body"], :2] - s.task_state.support_foot_start_xy


def obs_ball_drift(s: SimState) -> torch.Tensor:
    """The ball's horizontal displacement from where it was placed (m, world frame), (N, 2): what the
    ball-displacement termination reads (privileged: critic only)."""
    return ball_pos_w(s)[:, :2] - s.task_state.ball_spawn_xy


# ---------------------------------------------------------------------------- privileged-state edits
def edit_termination_references(env) -> None:
    """Move the references the terminations measure from (the support foot's start, the ball's spawn point):
    state no actor may observe, and the critic must."""
    env.task.state.support_foot_start_xy += torch.tensor([0.04, -0.03])
    env.task.state.ball_spawn_xy += torch.tensor([-0.05, 0.06])


def edit_ball_pose_and_velocity(env) -> None:
    """Move the ball and set it rolling (what a blind actor must not observe directly)."""
    env.task.ball.translate(delta=torch.tensor([0.12, -0.07]))
    env.task.ball.set_velocity(lin=torch.tensor([0.8, -0.3, 0.0]), ang=torch.tensor([2.0, 7.0, 0.5]))


# ---------------------------------------------------------------------------- reward terms
def rew_foot_above_ball(s: SimState, std: float, kernel: str = "gaussian",
                        target_height: float | None = None) -> torch.Tensor:
    """The distance kernel (`mdp.distance_kernel`: "gaussian" exp(-d^2 / std^2), "linear" 1 - tanh(d / std)) of
    d, the horizontal distance from the kicking foot's sole centre to the ball centre; with `target_height` h
    (m), d is the 3-D distance to the point h above the ball centre instead (h = the ball's radius: its top,
    where a trapping sole rests), so that a sole sliding on the floor toward the ball is still h + r away."""
    if target_height is None:
        d = kick_foot_point(s)[:, :2] - ball_pos_w(s)[:, :2]
        if kernel == "gaussian":  # from the squared distance, as the task has always computed it
            return mu.exp_tracking(mu.l2(d), std)
        return mdp.distance_kernel(d.norm(dim=-1), std, kernel)
    rel = kick_foot_point(s) - ball_pos_w(s)
    rel[:, 2] -= float(target_height)  # from the point target_height above the ball centre
    return mdp.distance_kernel(rel.norm(dim=-1), std, kernel)


def foot_ball_dist(s: SimState) -> torch.Tensor:
    """Horizontal distance (m) from the kicking foot's sole centre to the ball centre, (N,)."""
    return (kick_foot_point(s)[:, :2] - ball_pos_w(s)[:, :2]).norm(dim=-1)


def rew_foot_ball_approach(s: SimState, std: float, kernel: str = "gaussian") -> torch.Tensor:
    """Progress toward the ball (optional, `task.rewards.foot_ball_approach={weight: W, std: S}`): the change of
    the distance kernel k(d) of the sole-ball distance over this control step, per second, (k(d_t) - k(d_t-1)) /
    dt: a potential-based shaping term (Ng et al. 1999) with the potential 0 in a terminal state, so a step that
    ends the episode as a failure pays -k(d_t-1) / dt. An episode's sum is then k(d_T) - k(d_0) when it times out
    and -k(d_0) when it fails, whatever the path: standing near the ball pays nothing per step (unlike
    `foot_above_ball`), and neither does diving at the ball and falling (measured: with the potential kept at a
    failure, 99.7 % of the training episodes ended by a fall within 0.5 s, iterations 170-189)."""
    st = s.task_state
    def k(d):
        return mdp.distance_kernel(d, std, kernel)

    after = torch.where(s.extras["terminated"], torch.zeros_like(st.foot_ball_dist), k(st.foot_ball_dist))
    return (after - k(st.foot_ball_dist_prev)) / s.dt


def rew_foot_lift_near_ball(s: SimState, std: float, height: float) -> torch.Tensor:
    """Shaping toward a trap (optional, off in the yaml;
    `task.rewards.foot_lift_near_ball={weight: W, std: S, height: H}`): the
    kicking sole's height above the floor as a fraction of `height` (m; clipped to [0, 1]; the ball's top, 0.22,
    is where a trap puts it), times the gaussian kernel of its horizontal distance to the ball centre: lifting the
    foot pays only near the ball."""
    if not (float(std) > 0.0 and float(height) > 0.0):
        raise ConfigError(f"task.rewards.foot_lift_near_ball: std and height must be > 0 (m), got std={std} "
                          f"height={height}")
    sole, ball = kick_foot_point(s), ball_pos_w(s)
    near = mu.exp_tracking(mu.l2(sole[:, :2] - ball[:, :2]), std)
    return near * (sole[:, 2] / float(height)).clamp(0.0, 1.0)


def rew_foot_ball_contact(s: SimState, min_sole_height: float | None = None) -> torch.Tensor:
    """1 while the kicking foot touches the ball; with `min_sole_height` h (m), only while the sole centre is also
    at least h above the ball centre: a touch from above, where a trap presses the ball into the floor (a sole
    flat on the ball's top is r = 0.11 m above its centre; a foot pushing its side from the floor is below it).
    A slow (damped) ball can be held by pressing its side, which a real ball does not allow; this pays only the
    contact that traps both (`task.rewards.foot_ball_contact.min_sole_height`; the success metric counts every
    right-foot contact either way)."""
    touching = s.task_state.foot_ball_contact
    if min_sole_height is None:
        return touching.float()
    above = kick_foot_point(s)[:, 2] - ball_pos_w(s)[:, 2] >= float(min_sole_height)
    return (touching & above).float()


def rew_support_foot_motion(s: SimState) -> torch.Tensor:
    """Squared horizontal speed (m^2/s^2) of the support foot: it should stay planted."""
    return s.task_state.support_foot_speed_sq


# ---------------------------------------------------------------------------- terminations
def term_illegal_ball_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the kicking foot touches the ball (subtree matches > the foot's matches)."""
    return s.contact_count["ball_robot"] > s.contact_count["ball_kick_foot"]


def term_ball_displacement(s: SimState, max_distance: float) -> torch.Tensor:
    """The ball's centre moved more than `max_distance` (m, horizontal) from where it was placed (kicked away)."""
    return (ball_pos_w(s)[:, :2] - s.task_state.ball_spawn_xy).norm(dim=-1) > float(max_distance)


def term_ball_force(s: SimState, max_force: float) -> torch.Tensor:
    """The kicking foot presses on the ball with more than `max_force` (N)."""
    return s.contact_force["ball_kick_foot"] > float(max_force)


def term_support_foot_motion(s: SimState, max_distance: float) -> torch.Tensor:
    """The support foot moved more than `max_distance` (m, horizontal) from where it started."""
    drift = s.body_pos[:, s.extras["support_foot_body"], :2] - s.task_state.support_foot_start_xy
    return drift.norm(dim=-1) > float(max_distance)
