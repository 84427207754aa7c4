"""Suitcase's observation, reward and termination terms and its privileged-state edits: pure functions of the
batch state (`SimState`; the task's memory is `state.task_state`, a `SuitcaseState`).

Contacts come from MuJoCo contact sensors (read one physics substep, 5 ms, before the end of a control step):
each hand (its wrist-pitch link and plate) and the case, and the table; the right plate and the bar; the whole
robot and the case, and the table; the case and the table; the whole robot and the floor. "Illegal" contacts
are counted as a subtree sensor's matches minus the hands' matches.
"""

from __future__ import annotations

import functools
import re

import torch

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.math_utils import rotation_6d
from blinddex.envs.object_task import body_point
from blinddex.envs.state import SimState
from blinddex.errors import ConfigError


# ---------------------------------------------------------------------------- case and hand state
def case_pos_w(s: SimState) -> torch.Tensor:
    """The case's centre in the world, (N, 3)."""
    return mdp.object_pos_w(s, "case")


def case_quat_w(s: SimState) -> torch.Tensor:
    return mdp.object_quat_w(s, "case")


_torso = mdp.torso_pose


def case_in_torso(s: SimState) -> tuple[torch.Tensor, torch.Tensor]:
    """(case centre (N, 3) m, case orientation (N, 4)) relative to the torso, in the torso frame."""
    return mdp.object_in_torso(s, "case")


def case_tilt_cos(s: SimState) -> torch.Tensor:
    """cos of the angle between the case's z axis and the world's up, (N,)."""
    up = mu.quat_rotate(case_quat_w(s).float(), torch.tensor([0.0, 0.0, 1.0]).expand(s.qpos.shape[0], 3))
    return up[:, 2]


def handle_gap_point(s: SimState) -> torch.Tensor:
    """World position of the centre of the gap under the bar (where an inserted hand sits), (N, 3)."""
    ex = s.extras
    H = s.task_state.case_size[:, 2]
    z = H / 2 - (ex["recess_depth"] + 2 * ex["bar_radius"]) / 2
    local = torch.stack([torch.zeros_like(z), torch.zeros_like(z), z], -1)
    return case_pos_w(s).float() + mu.quat_rotate(case_quat_w(s).float(), local)


def hand_frame(s: SimState) -> tuple[torch.Tensor, torch.Tensor]:
    """(centre (N, 3), orientation (N, 4)) of the right hand's plate in the world."""
    b = s.extras["right_hand_body"]
    return body_point(s, b, s.extras["hand_offset"]), s.body_quat[:, b]


def plate_under_bar(s: SimState) -> torch.Tensor:
    """The right plate touches the bar from below: in contact with it and its centre below the bar's axis in the
    case's frame (an inserted hand; a plate resting on the bar's top is above it), (N,) bool."""
    centre, _ = hand_frame(s)
    rel = mu.quat_rotate_inverse(case_quat_w(s).float(), centre - case_pos_w(s).float())
    axis_z = s.task_state.case_size[:, 2] / 2 - s.extras["bar_radius"]
    return (s.contact_count["rhand_bar"] > 0) & (rel[:, 2] < axis_z)


_BOTTOM_CORNERS = torch.tensor([[1.0, 1.0, -1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, -1.0]])


def case_bottom_corners_w(s: SimState) -> torch.Tensor:
    """World positions of the four corners of the case's bottom face, (N, 4, 3)."""
    n = s.qpos.shape[0]
    local = _BOTTOM_CORNERS * (s.task_state.case_size / 2)[:, None, :]  # case_size: extents along x, y, z
    q = case_quat_w(s).float()[:, None, :].expand(n, 4, 4).reshape(-1, 4)
    return case_pos_w(s).float()[:, None, :] + mu.quat_rotate(q, local.reshape(-1, 3)).reshape(n, 4, 3)


def lift_height(s: SimState) -> torch.Tensor:
    """How far the case's lowest bottom corner is above the table top (m), (N,): 0 while it stands on the table
    and while it is tipped onto a bottom edge (the centre's height would pay for tilting: a 0.30 x 0.12 m case
    tipped 20 deg raises its centre 1.1 cm)."""
    return case_bottom_corners_w(s)[..., 2].min(-1).values - s.task_state.table_top


# ---------------------------------------------------------------------------- observation terms
def obs_object_state(s: SimState) -> torch.Tensor:
    """Case position, 6-D rotation, linear and angular velocity in the torso frame, its size, and the table
    top's height relative to the torso (privileged), (N, 19)."""
    tp, tq = _torso(s)
    rel, q = case_in_torso(s)
    a = s.extras["case_qvel_adr"]
    lin = mu.quat_rotate_inverse(tq, s.qvel[:, a : a + 3].float())
    ang_w = mu.quat_rotate(case_quat_w(s).float(), s.qvel[:, a + 3 : a + 6].float())
    st = s.task_state
    table = (st.table_top - tp[:, 2])[:, None]
    return torch.cat([rel, rotation_6d(q), lin, mu.quat_rotate_inverse(tq, ang_w), st.case_size, table], -1)


def obs_case_pos(s: SimState) -> torch.Tensor:
    """Case centre in the torso frame (m), (N, 3): estimator target."""
    return case_in_torso(s)[0]


def obs_case_rot6d(s: SimState) -> torch.Tensor:
    """Case orientation in the torso frame, 6-D representation, (N, 6): estimator target."""
    return rotation_6d(case_in_torso(s)[1])


def obs_case_size(s: SimState) -> torch.Tensor:
    """Case extents along its own x (thickness), y (length), z (height) axes (m), (N, 3): estimator target."""
    return s.task_state.case_size


def obs_hand_contacts(s: SimState) -> torch.Tensor:
    """1 where: the right hand's plate touches the bar, the right hand (wrist or plate) the case, the left hand
    the case, a hand the table (privileged), (N, 4)."""
    c = s.contact_count
    return torch.stack([c["rhand_bar"] > 0, c["rhand_case"] > 0, c["lhand_case"] > 0,
                        (c["lhand_table"] + c["rhand_table"]) > 0], -1).float()


def obs_feet_timers(s: SimState) -> torch.Tensor:
    """[time with neither foot on the floor (s), the faster foot's slide over the floor (m/s)], (N, 2): what the
    feet-off-ground and foot-slide terminations read (privileged: critic only)."""
    return torch.stack([s.task_state.airborne_s, s.task_state.foot_slide_speed], dim=-1)


# ---------------------------------------------------------------------------- privileged-state edits
def edit_termination_references(env) -> None:
    """Change the timers the feet terminations read: state no actor may observe, and the critic must."""
    env.task.state.airborne_s += 0.02
    env.task.state.foot_slide_speed += 0.1


def edit_case_and_table(env) -> None:
    """Move and spin the case and raise the table (what a blind actor must not observe directly)."""
    env.task.case.translate(delta=torch.tensor([0.06, -0.05, 0.02]))
    env.task.case.set_velocity(lin=torch.tensor([0.2, 0.1, 0.0]), ang=torch.tensor([0.0, 0.0, 1.5]))
    env.task.mocap_pos[:, env.task.table_mocap, 2] += 0.03
    env.task.state.table_top += 0.03


# ---------------------------------------------------------------------------- reward terms
def rew_hand_to_handle(s: SimState, std: float) -> torch.Tensor:
    """exp(-d^2 / std^2), d from the right hand's plate centre to the gap under the bar."""
    return mu.exp_tracking(mu.l2(hand_frame(s)[0] - handle_gap_point(s)), std)


def rew_hand_alignment(s: SimState, std: float) -> torch.Tensor:
    """Near the gap (gate exp(-d^2 / std^2)): the plate flat (its thin axis vertical) and its long axis across
    the bar (perpendicular to the case's y axis), each in [0, 1], multiplied."""
    centre, q = hand_frame(s)
    n = q.shape[0]
    thin = mu.quat_rotate(q, torch.tensor([0.0, 1.0, 0.0]).expand(n, 3))
    long = mu.quat_rotate(q, torch.tensor([1.0, 0.0, 0.0]).expand(n, 3))
    bar = mu.quat_rotate(case_quat_w(s).float(), torch.tensor([0.0, 1.0, 0.0]).expand(n, 3))
    flat = thin[:, 2].abs()
    across = 1.0 - (long * bar).sum(-1).abs()
    return mu.exp_tracking(mu.l2(centre - handle_gap_point(s)), std) * flat * across


def rew_handle_contact(s: SimState, from_below: bool = False) -> torch.Tensor:
    """1 while the right hand touches the bar; `from_below`: only while it touches it from below (inserted,
    `plate_under_bar`), not while it rests on the bar's top."""
    if from_below:
        return plate_under_bar(s).float()
    return (s.contact_count["rhand_bar"] > 0).float()


def rew_lift(s: SimState, target_m: float) -> torch.Tensor:
    """While the right hand touches the bar: the case's lowest bottom corner above the table, as a fraction of
    `target_m` (clipped to [0, 1]; tilting the case on an edge earns nothing)."""
    return (lift_height(s) / float(target_m)).clamp(0.0, 1.0) * (s.contact_count["rhand_bar"] > 0).float()


def rew_lift_load(s: SimState) -> torch.Tensor:
    """While the right plate touches the bar from below (`plate_under_bar`): the share of the case's weight it
    takes off the table, clamp(1 - |table force on the case| / (m g), 0, 1): 0 while the table carries it all
    (or the hand presses it down), 1 once it is clear; a lift's first millimetre has nothing else to pay it (the
    lift term pays the height of the lowest corner, 0 until the whole bottom is off)."""
    weight = s.task_state.case_mass * 9.81
    share = (1.0 - s.contact_force["case_table"] / weight).clamp(0.0, 1.0)
    return share * plate_under_bar(s).float()


def rew_case_upright(s: SimState) -> torch.Tensor:
    """1 - cos(tilt) of the case: 0 while upright (a penalty with a negative weight)."""
    return 1.0 - case_tilt_cos(s)


# ---------------------------------------------------------------------------- terminations
def term_feet_off_ground(s: SimState, max_s: float) -> torch.Tensor:
    """Neither foot has touched the floor for more than `max_s` (s) (the standing start can leave both soles a
    millimetre above the floor for a step or two)."""
    return s.task_state.airborne_s > float(max_s) + 1e-6


def term_foot_slide(s: SimState, max_speed: float) -> torch.Tensor:
    """A foot on the floor slides faster than `max_speed` (m/s, horizontal, between two control steps in
    contact)."""
    return s.task_state.foot_slide_speed > float(max_speed)


def joint_velocity_limits(names, max_qd: float, per_joint=None) -> torch.Tensor:
    """Each joint's velocity limit (rad/s), (J,): that of the first `per_joint` regular expression matching its
    whole name (in order), else `max_qd`. A pattern that is not a regular expression or matches no joint is a
    ConfigError. (Cached: the termination reads it every step.)"""
    items = tuple((str(k), float(v)) for k, v in (per_joint or {}).items())
    return _joint_velocity_limits(tuple(names), float(max_qd), items)


@functools.lru_cache(maxsize=16)
def _joint_velocity_limits(names: tuple[str, ...], max_qd: float, per_joint: tuple[tuple[str, float], ...]):
    for pattern, _ in per_joint:
        try:
            matched = any(re.fullmatch(pattern, n) for n in names)
        except re.error as exc:
            raise ConfigError(f"task.terminations.joint_velocity.per_joint: {pattern!r} is not a regular "
                              f"expression ({exc})") from None
        if not matched:
            raise ConfigError(f"task.terminations.joint_velocity.per_joint: {pattern!r} matches no joint; the "
                              f"joints: {', '.join(names)}")
    return torch.tensor([next((v for p, v in per_joint if re.fullmatch(p, n)), max_qd) for n in names])


def term_joint_velocity(s: SimState, max_qd: float, per_joint=None) -> torch.Tensor:
    """A joint turns faster than its limit (rad/s): `max_qd`, or that of the first `per_joint` pattern
    (regular expression -> rad/s) its name matches (the light, low-gain wrists reach 25 rad/s under
    exploration noise alone)."""
    return (s.qd.abs() > joint_velocity_limits(s.extras["joint_names"], max_qd, per_joint)).any(-1)


def term_suitcase_tilt(s: SimState) -> torch.Tensor:
    """The case tilted more than `tip_deg` (task config) from upright: it has tipped."""
    return s.task_state.tipped_now


def term_suitcase_drop(s: SimState) -> torch.Tensor:
    """The case's centre fell below the table top (off the table)."""
    return case_pos_w(s)[:, 2].float() < s.task_state.table_top


def term_illegal_table_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the hands (wrist-pitch link and plate) touches the table."""
    c = s.contact_count
    return c["table_robot"] > c["lhand_table"] + c["rhand_table"]


def term_illegal_case_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the hands (wrist-pitch link and plate) touches the case."""
    c = s.contact_count
    return c["case_robot"] > c["lhand_case"] + c["rhand_case"]
