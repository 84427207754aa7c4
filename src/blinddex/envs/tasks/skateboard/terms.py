"""Skateboard's observation, reward and termination terms and its privileged-state edits: pure functions of the
batch state (`SimState`; the task's memory is `state.task_state`, a `SkateboardState`).

Contacts come from MuJoCo contact sensors (read one physics substep, 5 ms, before the end of a control step):
each foot and the deck, each foot and any part of the board, the whole robot and the whole board, the whole
robot and the floor, each foot and the floor.
"""

from __future__ import annotations

import math

import torch

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.math_utils import rotation_6d
from blinddex.envs.object_task import sole_points
from blinddex.envs.state import SimState


# ---------------------------------------------------------------------------- board state
def board_pos_w(s: SimState) -> torch.Tensor:
    """Board (deck) centre in the world, (N, 3)."""
    return mdp.object_pos_w(s, "board")


def board_quat_w(s: SimState) -> torch.Tensor:
    return mdp.object_quat_w(s, "board")


_torso = mdp.torso_pose


def board_in_torso(s: SimState) -> tuple[torch.Tensor, torch.Tensor]:
    """(board position (N, 3) m, board orientation (N, 4)) relative to the torso, in the torso frame."""
    return mdp.object_in_torso(s, "board")


def bolt_points(s: SimState) -> torch.Tensor:
    """World positions of the front and rear bolts (on the deck's top, above each truck), (N, 2, 3)."""
    off = s.extras["bolt_offsets"]  # (2, 3) in the board frame
    n = s.qpos.shape[0]
    q = board_quat_w(s).float()
    pts = [board_pos_w(s).float() + mu.quat_rotate(q, off[i].expand(n, 3)) for i in range(2)]
    return torch.stack(pts, dim=1)


# ---------------------------------------------------------------------------- observation terms
def obs_object_state(s: SimState) -> torch.Tensor:
    """Board position, 6-D rotation, linear and angular velocity in the torso frame (privileged), (N, 15)."""
    _, tq = _torso(s)
    rel, q = board_in_torso(s)
    a = s.extras["board_qvel_adr"]
    lin = mu.quat_rotate_inverse(tq, s.qvel[:, a : a + 3].float())
    ang_w = mu.quat_rotate(board_quat_w(s).float(), s.qvel[:, a + 3 : a + 6].float())  # body -> world
    return torch.cat([rel, rotation_6d(q), lin, mu.quat_rotate_inverse(tq, ang_w)], dim=-1)


def obs_board_pos(s: SimState) -> torch.Tensor:
    """Board centre in the torso frame (m), (N, 3): estimator target."""
    return board_in_torso(s)[0]


def obs_board_rot6d(s: SimState) -> torch.Tensor:
    """Board orientation in the torso frame as the 6-D representation, (N, 6): estimator target."""
    return rotation_6d(board_in_torso(s)[1])


def obs_feet_on_deck(s: SimState) -> torch.Tensor:
    """1 where a foot touches the deck (privileged), (N, 2)."""
    return s.task_state.feet_on_deck.float()


def obs_board_drift(s: SimState) -> torch.Tensor:
    """The board's horizontal displacement from where it was placed (m, world frame), (N, 2): what the
    board-displacement termination reads (privileged: critic only)."""
    return board_pos_w(s)[:, :2].float() - s.task_state.board_spawn_xy


def obs_touch_state(s: SimState) -> torch.Tensor:
    """[touched yet, time left before the contact deadline (s, 0 once touched), time with neither foot on the
    floor nor on the board (s), the soles' slide over the deck (m/s)], (N, 4): what the contact-timing, foot-lift
    and slip terminations read (privileged: critic only; the elapsed time is `episode_time`)."""
    st = s.task_state
    touched = ~st.first_touch_s.isnan()
    left = (s.extras["contact_deadline_s"] - s.step.float() * s.dt).clamp_min(0.0).masked_fill(touched, 0.0)
    return torch.stack([touched.float(), left, st.flight_s, st.deck_slip], dim=-1)


# ---------------------------------------------------------------------------- privileged-state edits
def edit_termination_references(env) -> None:
    """Change what the terminations measure against (the board's spawn point, the touch and flight timers):
    state no actor may observe, and the critic must."""
    st = env.task.state
    st.board_spawn_xy += torch.tensor([0.05, -0.04])
    st.first_touch_s[0] = 0.3
    st.flight_s += 0.02


def edit_board_pose_and_velocity(env) -> None:
    """Move and spin the board (what a blind actor must not observe directly)."""
    env.task.board.translate(delta=torch.tensor([0.1, -0.08]))
    env.task.board.set_velocity(lin=torch.tensor([0.5, 0.3, 0.0]), ang=torch.tensor([0.0, 0.0, 2.0]))


# ---------------------------------------------------------------------------- rewards
def rew_feet_on_bolts(s: SimState, std: float) -> torch.Tensor:
    """Mean over the two feet of exp(-d^2 / std^2), d the distance from a sole's centre to its bolt, for the
    better of the two foot-to-bolt assignments (either foot may go forward)."""
    soles, bolts = sole_points(s), bolt_points(s)
    k = lambda i, j: mu.exp_tracking(mu.l2(soles[:, i] - bolts[:, j]), std)  # noqa: E731
    return 0.5 * torch.maximum(k(0, 0) + k(1, 1), k(0, 1) + k(1, 0))


def rew_torso_over_board(s: SimState, std: float) -> torch.Tensor:
    """exp(-d^2 / std^2), d the horizontal distance from the torso to the deck's centre."""
    pos, _ = _torso(s)
    return mu.exp_tracking(mu.l2(pos[:, :2] - board_pos_w(s)[:, :2].float()), std)


def rew_feet_on_deck(s: SimState) -> torch.Tensor:
    """1 while both feet touch the deck and neither the floor; 0.5 for one foot on the deck."""
    st = s.task_state
    on = st.feet_on_deck.float()
    return on.mean(-1) * (1.0 - 0.5 * (st.feet_on_floor.float().sum(-1) > 0).float() * (on.sum(-1) == 2))


def rew_deck_level(s: SimState) -> torch.Tensor:
    """Squared horizontal part of gravity in the board's frame: 0 when the deck is level."""
    g = mu.quat_rotate_inverse(board_quat_w(s).float(), torch.tensor([0.0, 0.0, -1.0]).expand(s.qpos.shape[0], 3))
    return mu.l2(g[:, :2])


# ---------------------------------------------------------------------------- terminations
def term_illegal_board_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the feet touches any part of the board (deck, trucks, wheels); a foot on a
    wheel or a truck is legal, as on the deck."""
    return s.contact_count["board_robot"] > sum(s.contact_count[f"boardall_{f}"] for f in s.extras["feet"])


def term_board_force(s: SimState, max_force: float) -> torch.Tensor:
    """A foot presses on the deck with more than `max_force` (N): a stamp, not a step."""
    return torch.stack([s.contact_force[f"board_{f}"] for f in s.extras["feet"]], -1).max(-1).values > float(max_force)


def term_board_displacement(s: SimState, max_distance: float) -> torch.Tensor:
    """The board's centre moved more than `max_distance` (m, horizontal) from where it was placed."""
    return (board_pos_w(s)[:, :2].float() - s.task_state.board_spawn_xy).norm(dim=-1) > float(max_distance)


def term_board_slip(s: SimState, max_speed: float) -> torch.Tensor:
    """A sole slides over the deck faster than `max_speed` (m/s): its centre, in the board's frame, moved
    that fast across the deck's plane between two control steps on which it touched the deck (a foot that
    drags the board with it does not slide)."""
    return s.task_state.deck_slip > float(max_speed)


def term_foot_lift(s: SimState, max_flight_s: float) -> torch.Tensor:
    """Both feet off the floor and off the board for more than `max_flight_s` (s): no jump onto the board (our
    reading of the paper's foot-lift constraint: one foot must always bear on something)."""
    return s.task_state.flight_s > float(max_flight_s) + 1e-6


def term_contact_timing(s: SimState, max_first_touch_s: float) -> torch.Tensor:
    """No contact with the board `max_first_touch_s` (s) into the episode (our reading of the paper's
    contact-timing constraint: seeking must find the board early enough to leave time for the mount)."""
    return s.task_state.first_touch_s.isnan() & (s.step.float() * s.dt >= float(max_first_touch_s) - 1e-6)


def term_board_tilt(s: SimState, max_tilt_deg: float) -> torch.Tensor:
    """The deck tilted more than `max_tilt_deg` from level (flipped or standing on its edge)."""
    g = mu.quat_rotate_inverse(board_quat_w(s).float(), torch.tensor([0.0, 0.0, -1.0]).expand(s.qpos.shape[0], 3))
    return g[:, 2] > -math.cos(math.radians(float(max_tilt_deg)))
