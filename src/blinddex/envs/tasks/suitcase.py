"""Suitcase lifting (paper: "Gentle Blind Manipulation (Suitcase)"): find a slender case on a table by touch,
feel for its recessed top handle, insert the right hand under the handle's bar and lift the case clear of the
table without tipping it over.

The scene is written here with `mujoco.MjSpec` (no asset to download):

- **Table**: a mocap body (its height is state: set per environment at every reset, never seen by a blind
  actor); a slab without legs (the robot's knees fit under it; a mocap body needs no support).
- **Suitcase**: a free body, a slender drill case standing on its bottom, broad faces towards the robot. Its
  frame: origin at the centre of its bounding box; x through its thickness (the tippy direction), y along its
  length (the handle's bar), z up. Geoms: the lower body below the recess, two end blocks beside the recess,
  and the bar (a capsule) spanning the recess at the top, flush with the top surface. The recess is open
  through both broad faces, so a flat hand can slide under the bar from the front.
- **Hands**: the G1's hand collision capsules are replaced by plain box geoms, flat plates ("plastic
  rectangles") on the wrist-yaw links.

Each environment draws the case's size (length, height, thickness) and mass at every reset: the geoms' sizes
and positions and the body's mass and inertia (a solid box of that size) are per-simulation model fields; the
model is compiled at the largest size, so its collision bounding volumes hold every size. Weights, ranges and
thresholds live in conf/task/suitcase.yaml.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, List

import torch
from omegaconf import MISSING

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.object_task import (ObjectTask, body_point, obs_feet_contact,  # noqa: F401 (re-exported)
                                       object_obs_terms, object_plot_panels, object_reward_terms,
                                       term_illegal_ground_contact)
from blinddex.envs.state import SimState
from blinddex.envs.task import Marker, TaskCfg
from blinddex.envs.math_utils import rotation_6d, rotation_angle_deg
from blinddex.errors import ConfigError

if TYPE_CHECKING:  # the simulator is imported where a scene is built, so the task registry loads without it
    import mujoco
    import numpy as np

CASE_BODY, CASE_JOINT, TABLE_BODY = "suitcase", "suitcase_joint", "table"
CASE_GEOMS = ("case_lower", "case_end_left", "case_end_right", "case_bar")
HANDS = ("left_wrist_yaw_link", "right_wrist_yaw_link")  # the plates' links: the bar contact, the hand frame
# A hand, for the legal-contact tests (case, table): the wrist-pitch link and the plate below it. The plate
# is 9 cm long; the wrist-pitch capsule (radius 3.5 cm) ends 6.1 cm behind the plate's centre, so with the
# plate centred in the gap of a case over ~12 cm thick (the range is 10-13) the wrist presses the near broad
# face: that is the hand touching the case, not an elbow. (Excluding or shortening the capsule instead would
# let the wrist pass through the case.)
HAND_ROOTS = ("left_wrist_pitch_link", "right_wrist_pitch_link")


@dataclass
class CaseSpawnCfg:
    x: List[float] = MISSING
    y: List[float] = MISSING
    yaw_deg: float = MISSING


@dataclass
class CaseCfg:
    # a slender hard drill case (no public asset; typical drill cases 0.38-0.45 x 0.30-0.35 x 0.10-0.13 m, 2-4 kg)
    length: List[float] = MISSING     # m, along the bar
    height: List[float] = MISSING     # m
    thickness: List[float] = MISSING  # m, front to back
    mass: List[float] = MISSING         # kg
    recess_depth: float = MISSING    # m below the top surface (typical 30-40 mm)
    recess_span: float = MISSING     # m along the bar (typical 100-120 mm)
    bar_radius: float = MISSING     # m (a 22 mm bar; typical 20-25 mm), flush with the top surface
    friction: float = MISSING         # hard plastic
    spawn: CaseSpawnCfg = field(default_factory=CaseSpawnCfg)


@dataclass
class TableCfg:
    height: List[float] = MISSING  # m, the top surface above the floor
    near_edge_x: float = MISSING     # m ahead of the robot's starting pelvis
    thickness: float = MISSING       # m, the top slab
    depth: float = MISSING            # m, front to back
    width: float = MISSING            # m
    friction: float = MISSING


@dataclass
class HandCfg:
    half_size: List[float] = MISSING  # m: long, thin, wide
    pos: List[float] = MISSING  # in the wrist-yaw link's frame


@dataclass
class SuitcaseCfg(TaskCfg):
    success_lift_m: float = MISSING     # the case's bottom this far above the table top, not touching it ...
    success_hold_s: float = MISSING      # ... for this long without a break
    tip_deg: float = MISSING            # a case tilted more than this from upright has tipped
    torso_body: str = MISSING
    case: CaseCfg = field(default_factory=CaseCfg)
    table: TableCfg = field(default_factory=TableCfg)
    hand: HandCfg = field(default_factory=HandCfg)


# ============================================================================ the scene
def _quat_x(angle: float) -> list[float]:
    return [math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]


def case_geometry(length, height, thickness, recess_depth: float, recess_span: float, bar_radius: float):
    """Sizes and positions (case frame) of the case's geoms for one size: {geom: (size (3,), pos (3,))}.
    Works on floats or on (k,) tensors (then each entry is a (k, 3) pair)."""
    as_t = lambda v: torch.as_tensor(v, dtype=torch.float64)  # noqa: E731
    L, H, W = as_t(length), as_t(height), as_t(thickness)
    d, span, r = recess_depth, recess_span, bar_radius
    z = torch.zeros_like(L)
    end_half = (L - span) / 4
    out = {
        "case_lower": (torch.stack([W / 2, L / 2, (H - d) / 2], -1), torch.stack([z, z, z - d / 2], -1)),
        "case_end_left": (torch.stack([W / 2, end_half, z + d / 2], -1),
                          torch.stack([z, span / 2 + end_half, H / 2 - d / 2], -1)),
        "case_end_right": (torch.stack([W / 2, end_half, z + d / 2], -1),
                           torch.stack([z, -(span / 2 + end_half), H / 2 - d / 2], -1)),
        # a capsule along the case's y axis: radius, half-length of its cylinder
        "case_bar": (torch.stack([z + r, z + span / 2, z], -1), torch.stack([z, z, H / 2 - r], -1)),
    }
    return out


def box_inertia(mass, length, height, thickness) -> torch.Tensor:
    """Principal inertia (case frame x, y, z) of a solid box of the case's size, (k, 3)."""
    m, L, H, W = (torch.as_tensor(v, dtype=torch.float64) for v in (mass, length, height, thickness))
    return torch.stack([m * (L**2 + H**2), m * (W**2 + H**2), m * (W**2 + L**2)], -1) / 12.0


def add_table_and_case(spec: mujoco.MjSpec, cfg) -> None:
    """Add the table (mocap) and the suitcase (free body, at its largest size) to `spec`."""
    import mujoco

    t, c = cfg["table"], cfg["case"]
    top = float(max(t["height"]))
    half_z = float(t["thickness"]) / 2  # a slab without legs: the robot's knees fit under it
    table = spec.worldbody.add_body(name=TABLE_BODY, mocap=True,
                                    pos=[float(t["near_edge_x"]) + float(t["depth"]) / 2, 0.0, top - half_z])
    table.add_geom(name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[float(t["depth"]) / 2, float(t["width"]) / 2, half_z],
                   friction=[float(t["friction"]), 0.005, 0.0001], contype=1, conaffinity=3,
                   rgba=[0.55, 0.42, 0.3, 1.0])
    L, H, W = (float(max(c[k])) for k in ("length", "height", "thickness"))
    case = spec.worldbody.add_body(name=CASE_BODY, pos=[0.5, -0.1, top + H / 2])
    case.add_freejoint(name=CASE_JOINT)
    case.explicitinertial = True
    case.mass = float(sum(c["mass"]) / 2)
    case.ipos = [0.0, 0.0, 0.0]
    case.inertia = box_inertia(case.mass, L, H, W).tolist()
    geo = case_geometry(L, H, W, float(c["recess_depth"]), float(c["recess_span"]), float(c["bar_radius"]))
    common = dict(friction=[float(c["friction"]), 0.005, 0.0001], contype=1, conaffinity=3, condim=3)
    for name in ("case_lower", "case_end_left", "case_end_right"):
        size, pos = geo[name]
        case.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=size.tolist(), pos=pos.tolist(),
                      rgba=[0.8, 0.12, 0.1, 1.0], **common)  # the paper draws the true case red
    size, pos = geo["case_bar"]
    case.add_geom(name="case_bar", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=size.tolist(), pos=pos.tolist(),
                  quat=_quat_x(math.pi / 2), rgba=[0.15, 0.15, 0.15, 1.0], **common)


def replace_hands(spec: mujoco.MjSpec, cfg) -> None:
    """The G1's hand collision capsules become flat box plates (same collision classes)."""
    import mujoco

    h = cfg["hand"]
    for geom in list(spec.geoms):  # renders show the plates, not the rubber hands (visual meshes)
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH and geom.meshname.endswith("rubber_hand"):
            spec.delete(geom)
    for side in ("left", "right"):
        old = spec.geom(f"{side}_hand_collision")
        contype, conaffinity = (old.contype, old.conaffinity) if old is not None else (1, 1)
        if old is not None:
            spec.delete(old)
        spec.body(f"{side}_wrist_yaw_link").add_geom(
            name=f"{side}_hand_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[float(v) for v in h["half_size"]],
            pos=[float(v) for v in h["pos"]], contype=contype, conaffinity=conaffinity, condim=3,
            rgba=[0.9, 0.9, 0.92, 1.0])


# ============================================================================ state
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
    H = ex["case_size"][:, 2]
    z = H / 2 - (ex["recess_depth"] + 2 * ex["bar_radius"]) / 2
    local = torch.stack([torch.zeros_like(z), torch.zeros_like(z), z], -1)
    return case_pos_w(s).float() + mu.quat_rotate(case_quat_w(s).float(), local)


def hand_frame(s: SimState) -> tuple[torch.Tensor, torch.Tensor]:
    """(centre (N, 3), orientation (N, 4)) of the right hand's plate in the world."""
    b = s.extras["right_hand_body"]
    return body_point(s, b, s.extras["hand_offset"]), s.body_quat[:, b]


_BOTTOM_CORNERS = torch.tensor([[1.0, 1.0, -1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, -1.0]])


def case_bottom_corners_w(s: SimState) -> torch.Tensor:
    """World positions of the four corners of the case's bottom face, (N, 4, 3)."""
    n = s.qpos.shape[0]
    local = _BOTTOM_CORNERS * (s.extras["case_size"] / 2)[:, None, :]  # case_size: extents along x, y, z
    q = case_quat_w(s).float()[:, None, :].expand(n, 4, 4).reshape(-1, 4)
    return case_pos_w(s).float()[:, None, :] + mu.quat_rotate(q, local.reshape(-1, 3)).reshape(n, 4, 3)


def lift_height(s: SimState) -> torch.Tensor:
    """How far the case's lowest bottom corner is above the table top (m), (N,): 0 while it stands on the table
    and while it is tipped onto a bottom edge (the centre's height would pay for tilting: a 0.30 x 0.12 m case
    tipped 20 deg raises its centre 1.1 cm)."""
    return case_bottom_corners_w(s)[..., 2].min(-1).values - s.extras["table_top"]


# ============================================================================ observation terms
def obs_object_state(s: SimState) -> torch.Tensor:
    """Case position, 6-D rotation, linear and angular velocity in the torso frame, its size, and the table
    top's height relative to the torso (privileged), (N, 19)."""
    tp, tq = _torso(s)
    rel, q = case_in_torso(s)
    a = s.extras["case_qvel_adr"]
    lin = mu.quat_rotate_inverse(tq, s.qvel[:, a : a + 3].float())
    ang_w = mu.quat_rotate(case_quat_w(s).float(), s.qvel[:, a + 3 : a + 6].float())
    table = (s.extras["table_top"] - tp[:, 2])[:, None]
    return torch.cat([rel, rotation_6d(q), lin, mu.quat_rotate_inverse(tq, ang_w), s.extras["case_size"], table], -1)


def obs_case_pos(s: SimState) -> torch.Tensor:
    """Case centre in the torso frame (m), (N, 3): estimator target."""
    return case_in_torso(s)[0]


def obs_case_rot6d(s: SimState) -> torch.Tensor:
    """Case orientation in the torso frame, 6-D representation, (N, 6): estimator target."""
    return rotation_6d(case_in_torso(s)[1])


def obs_case_size(s: SimState) -> torch.Tensor:
    """Case extents along its own x (thickness), y (length), z (height) axes (m), (N, 3): estimator target."""
    return s.extras["case_size"]


def obs_hand_contacts(s: SimState) -> torch.Tensor:
    """1 where: the right hand's plate touches the bar, the right hand (wrist or plate) the case, the left hand
    the case, a hand the table (privileged), (N, 4)."""
    c = s.contact_count
    return torch.stack([c["rhand_bar"] > 0, c["rhand_case"] > 0, c["lhand_case"] > 0,
                        (c["lhand_table"] + c["rhand_table"]) > 0], -1).float()


def obs_feet_timers(s: SimState) -> torch.Tensor:
    """[time with neither foot on the floor (s), the faster foot's slide over the floor (m/s)], (N, 2): what the
    feet-off-ground and foot-slide terminations read (privileged: critic only)."""
    return torch.stack([s.extras["airborne_s"], s.extras["foot_slide_speed"]], dim=-1)


def edit_termination_references(env) -> None:
    """Change the timers the feet terminations read: state no actor may observe, and the critic must."""
    env.task.extras["airborne_s"] += 0.02
    env.task.extras["foot_slide_speed"] += 0.1


def edit_case_and_table(env) -> None:
    """Move and spin the case and raise the table (what a blind actor must not observe directly)."""
    env.task.case.translate(delta=torch.tensor([0.06, -0.05, 0.02]))
    env.task.case.set_velocity(lin=torch.tensor([0.2, 0.1, 0.0]), ang=torch.tensor([0.0, 0.0, 1.5]))
    env.task.mocap_pos[:, env.task.table_mocap, 2] += 0.03
    env.task.extras["table_top"] += 0.03


# ============================================================================ rewards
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


def rew_handle_contact(s: SimState) -> torch.Tensor:
    """1 while the right hand touches the bar."""
    return (s.contact_count["rhand_bar"] > 0).float()


def rew_lift(s: SimState, target_m: float) -> torch.Tensor:
    """While the right hand touches the bar: the case's lowest bottom corner above the table, as a fraction of
    `target_m` (clipped to [0, 1]; tilting the case on an edge earns nothing)."""
    return (lift_height(s) / float(target_m)).clamp(0.0, 1.0) * (s.contact_count["rhand_bar"] > 0).float()


def rew_case_upright(s: SimState) -> torch.Tensor:
    """1 - cos(tilt) of the case: 0 while upright (a penalty with a negative weight)."""
    return 1.0 - case_tilt_cos(s)


# ============================================================================ terminations
def term_feet_off_ground(s: SimState, max_s: float) -> torch.Tensor:
    """Neither foot has touched the floor for more than `max_s` (s) (the standing start can leave both soles a
    millimetre above the floor for a step or two)."""
    return s.extras["airborne_s"] > float(max_s) + 1e-6


def term_foot_slide(s: SimState, max_speed: float) -> torch.Tensor:
    """A foot on the floor slides faster than `max_speed` (m/s, horizontal, between two control steps in
    contact)."""
    return s.extras["foot_slide_speed"] > float(max_speed)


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
    return s.extras["tipped_now"]


def term_suitcase_drop(s: SimState) -> torch.Tensor:
    """The case's centre fell below the table top (off the table)."""
    return case_pos_w(s)[:, 2].float() < s.extras["table_top"]


def term_illegal_table_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the hands (wrist-pitch link and plate) touches the table."""
    c = s.contact_count
    return c["table_robot"] > c["lhand_table"] + c["rhand_table"]


def term_illegal_case_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the hands (wrist-pitch link and plate) touches the case."""
    c = s.contact_count
    return c["case_robot"] > c["lhand_case"] + c["rhand_case"]


# ============================================================================ reach (tests, scripts/suitcase_reach.py)
# The joints that may move to put the right hand's plate in the gap with the pelvis and legs at the standing
# start: the waist (leaning) and the right arm.
REACH_JOINTS = ("waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint",
                *(f"right_{j}_joint" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
                                               "wrist_roll", "wrist_pitch", "wrist_yaw")))


@dataclass
class PlateFit:
    """A solved pose: the model's qpos, the plate centre's distance from the target (m), the plate's thin axis
    from vertical (deg) and its long axis from the asked direction (deg; 0 when none was asked)."""

    qpos: np.ndarray
    pos_err: float
    flat_deg: float
    across_deg: float


def gap_centre(x: float, y: float, table_top: float, height: float, recess_depth: float, bar_radius: float):
    """World position (3,) of the centre of the gap under the bar of an upright case whose centre stands at
    (x, y) on a table top at `table_top` (yaw, thickness and length do not move it)."""
    import numpy as np

    return np.array([x, y, table_top + height - (recess_depth + 2 * bar_radius) / 2])


def solve_plate_pose(model, data, target, hand_offset=(0.11, 0.0, 0.0), long_axis=None, joints=REACH_JOINTS,
                     iters: int = 300, restarts: int = 4, damping: float = 0.03, seed: int = 0) -> PlateFit:
    """Damped least squares on `model` from the pose in `data` (its other joints held): the right hand's plate
    centre to `target` (3,), its thin axis vertical and, with `long_axis` (3,), its long axis along it. Joint
    limits are kept by clamping; the best of the start pose and `restarts` random starts is returned."""
    import mujoco
    import numpy as np

    def skew(v):
        return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])

    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    qa, da = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
    lo, hi = model.jnt_range[jid].T
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, HANDS[1])
    off, up, target = np.asarray(hand_offset, float), np.array([0.0, 0.0, 1.0]), np.asarray(target, float)
    axis = None if long_axis is None else np.asarray(long_axis, float) / np.linalg.norm(long_axis)
    start = data.qpos.copy()
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(model)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    best = None
    for attempt in range(restarts + 1):
        d.qpos[:] = start
        if attempt:
            d.qpos[qa] = lo + rng.uniform(0.2, 0.8, len(jid)) * (hi - lo)
        for _ in range(iters + 1):
            mujoco.mj_kinematics(model, d)
            mujoco.mj_comPos(model, d)
            R = d.xmat[body].reshape(3, 3)
            p = d.xpos[body] + R @ off
            long, thin = R[:, 0], R[:, 1]
            sign = 1.0 if thin @ up >= 0 else -1.0  # either face of the plate up
            mujoco.mj_jac(model, d, jp, jr, p, body)
            # residuals: plate centre (m), thin axis to vertical and long axis to `axis` (unit vectors, weighted
            # 0.1 m per unit so that 1 cm weighs as ~6 deg); d(axis) = -skew(axis) J_rot dq
            rows, errs = [jp[:, da]], [target - p]
            rows.append(-0.1 * skew(thin) @ jr[:, da])
            errs.append(0.1 * (sign * up - thin))
            if axis is not None:
                rows.append(-0.1 * skew(long) @ jr[:, da])
                errs.append(0.1 * (axis - long))
            J, e = np.vstack(rows), np.concatenate(errs)
            dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(len(e)), e)
            dq *= min(1.0, 0.1 / max(np.abs(dq).max(), 1e-12))  # at most 0.1 rad a joint per iteration
            d.qpos[qa] = np.clip(d.qpos[qa] + dq, lo, hi)
        fit = PlateFit(d.qpos.copy(), float(np.linalg.norm(target - p)),
                       math.degrees(math.acos(min(1.0, abs(float(thin @ up))))),
                       0.0 if axis is None else math.degrees(math.acos(float(np.clip(long @ axis, -1.0, 1.0)))))
        if best is None or fit.pos_err + 1e-3 * fit.flat_deg < best.pos_err + 1e-3 * best.flat_deg:
            best = fit
        if best.pos_err < 1e-3 and best.flat_deg < 1.0:
            break
    return best


def spawn_reach(model, keyframe: int, cfg, tol_m: float = 0.005, tol_deg: float = 5.0) -> list[dict]:
    """The right hand's reach at every corner of the configured spawn box (case x, y, yaw: its limits and 0;
    table height; case height, thickness, length), the robot at `keyframe`: one row per corner with the
    solved plate's shortfall `pos_err` (m), `flat_deg` and `reached` (within `tol_m` and `tol_deg`). The plate
    is asked to lie flat at the centre of the gap; corners with the same gap centre share one solve."""
    import itertools

    import mujoco

    c, t = cfg["case"], cfg["table"]
    sp = c["spawn"]
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, keyframe)
    yaw = float(sp["yaw_deg"])
    solved: dict[tuple, PlateFit] = {}
    rows = []
    for x, y, yaw_deg, top, H, W, L in itertools.product(
            sp["x"], sp["y"], (-yaw, 0.0, yaw), t["height"], c["height"], c["thickness"], c["length"]):
        key = (float(x), float(y), round(float(top) + float(H), 9))
        if key not in solved:
            target = gap_centre(float(x), float(y), float(top), float(H), float(c["recess_depth"]),
                                float(c["bar_radius"]))
            solved[key] = solve_plate_pose(model, data, target, hand_offset=cfg["hand"]["pos"])
        fit = solved[key]
        rows.append({"x": float(x), "y": float(y), "yaw_deg": yaw_deg, "table_top": float(top), "height": float(H),
                     "thickness": float(W), "length": float(L), "pos_err": fit.pos_err, "flat_deg": fit.flat_deg,
                     "reached": fit.pos_err <= tol_m and fit.flat_deg <= tol_deg})
    return rows


class SuitcaseTask(ObjectTask):
    """Find the case by touch, insert the right hand under its handle bar and lift it clear; 8 s episodes."""

    name = "suitcase"
    Config = SuitcaseCfg
    variants = ("privileged", "distilled", "blind_nose", "blind_se", "blind_vs_nose", "blind_vs_se")
    object_name, object_joint = "case", CASE_JOINT
    termination_edit = staticmethod(edit_termination_references)
    object_edit = ("case_pose_velocity_and_table_height", edit_case_and_table)  # the privileged actor reads both
    obs_terms = object_obs_terms(obs_object_state, {
        "hand_contacts": obs_hand_contacts,
        "case_pos": obs_case_pos,
        "case_rot6d": obs_case_rot6d,
        "case_size": obs_case_size,
        "feet_timers": obs_feet_timers,
    })
    # the critic's extra state; `feet_timers` is what the feet terminations read
    privileged_terms = ("object_state", "hand_contacts", "base_lin_vel", "base_height", "feet_contact", "feet_timers")
    estimator_target_terms = ("case_pos", "case_rot6d", "case_size")
    estimator_units = {"case_pos": ("case_pos_cm", 100.0), "case_rot6d": ("case_rot6d", 1.0),
                       "case_size": ("case_size_cm", 100.0)}
    reward_terms = object_reward_terms({
        "hand_to_handle": rew_hand_to_handle,
        "hand_in_gap": rew_hand_to_handle,  # the same kernel, narrow: the insertion itself
        "hand_alignment": rew_hand_alignment,
        "handle_contact": rew_handle_contact,
        "lift": rew_lift,
        "case_upright": rew_case_upright,
    })
    termination_terms = {
        "fall": mdp.term_fall,
        "feet_off_ground": term_feet_off_ground,
        "foot_slide": term_foot_slide,
        "joint_velocity": term_joint_velocity,
        "suitcase_tilt": term_suitcase_tilt,
        "suitcase_drop": term_suitcase_drop,
        "illegal_table_contact": term_illegal_table_contact,
        "illegal_case_contact": term_illegal_case_contact,
        "illegal_ground_contact": term_illegal_ground_contact,
    }
    metric_names = ("hand_gap_dist",)
    episode_metric_names = ("success", "tipped", "lift_time", "max_lift", "first_touch_s", "first_handle_s")
    camera = {"lookat": (0.35, -0.1, 0.75), "distance": 2.2, "elevation": -20.0, "azimuth": 140.0}
    progress_keys = {"success": "episode/success", "tipped": "episode/tipped"}
    plot_panels = object_plot_panels((
        ("episode/tipped", "tipped (fraction of finished episodes)"),
        ("episode/hand_gap_dist", "right hand to the handle gap (m, mean)"),
    ), estimator=("estimator/rmse_case_pos_cm", "estimator: case position RMS error (cm)"))
    figure_keys = ("episode/success", "episode/tipped", "episode/length", "estimator/rmse_case_pos_cm")

    @classmethod
    def edit_spec(cls, spec: mujoco.MjSpec, cfg) -> None:
        from blinddex.robot import add_contact_sensor

        add_table_and_case(spec, cfg)
        replace_hands(spec, cfg)
        for side, root in zip(("lhand", "rhand"), HAND_ROOTS):  # the wrist and the plate (HAND_ROOTS)
            add_contact_sensor(spec, f"contact_{side}_case", root, subtree=True, other_body=CASE_BODY)
            add_contact_sensor(spec, f"contact_{side}_table", root, subtree=True, other_body=TABLE_BODY)
        add_contact_sensor(spec, "contact_rhand_bar", HANDS[1], "case_bar")
        add_contact_sensor(spec, "contact_case_robot", "pelvis", subtree=True, other_body=CASE_BODY)
        add_contact_sensor(spec, "contact_table_robot", "pelvis", subtree=True, other_body=TABLE_BODY)
        add_contact_sensor(spec, "contact_case_table", CASE_BODY, other_body=TABLE_BODY)
        add_contact_sensor(spec, "contact_robot_floor", "pelvis", "floor", subtree=True)

    def __init__(self, env, cfg):
        import mujoco

        super().__init__(env, cfg)
        n, m = self.num_envs, env.model
        body = self.body_id
        geom = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        self.case = self.object
        self.case_body = body(CASE_BODY)
        self.case_geoms = {g: geom(g) for g in CASE_GEOMS}
        self.table_mocap = int(m.body_mocapid[body(TABLE_BODY)])
        self.table_half_z = float(m.geom_size[geom("table_top"), 2])
        self.mocap_pos = env.mocap_positions()
        c = cfg["case"]
        self.extras.update({
            "right_hand_body": body(HANDS[1]),
            "hand_offset": torch.tensor([float(v) for v in cfg["hand"]["pos"]]),
            "feet_body": tuple(body(f) for f in env.robot_cfg["feet"]),
            "joint_names": tuple(env.robot.joint_names),  # the joint-velocity limits' patterns match these
            "recess_depth": float(c["recess_depth"]),
            "bar_radius": float(c["bar_radius"]),
            "case_size": torch.zeros(n, 3),  # extents along the case's x (thickness), y (length), z (height)
            "table_top": torch.zeros(n),
            "case_rest_z": torch.zeros(n),
            "tipped_now": torch.zeros(n, dtype=torch.bool),
            "tipped": torch.zeros(n, dtype=torch.bool),
            "lift_run": torch.zeros(n),
            "lift_time": torch.zeros(n),  # the longest unbroken time held clear this episode
            "max_lift": torch.zeros(n),
            "first_handle_s": torch.full((n,), math.nan),
            "feet_prev_xy": torch.zeros(n, 2, 2),
            "feet_on_floor": torch.zeros(n, 2, dtype=torch.bool),
            "foot_slide_speed": torch.zeros(n),
            "airborne_s": torch.zeros(n),  # s with neither foot on the floor, continuing
        })
        jv = (cfg.get("terminations") or {}).get("joint_velocity")
        if jv:  # a bad per-joint pattern is refused when the env is built, not at the first step
            joint_velocity_limits(self.extras["joint_names"], **jv)
        self._size = env.expanded("geom_size")
        self._gpos = env.expanded("geom_pos")

    def randomize(self, ids: torch.Tensor) -> None:
        """Per-env case: size (geoms resized and moved), mass and the inertia of a solid box of that size; the
        case and table keep their friction under the robot's friction randomization."""
        import mujoco

        c, k = self.cfg["case"], len(ids)
        L, H, W = (self._uniform(k, c[key]) for key in ("length", "height", "thickness"))
        mass = self._uniform(k, c["mass"])
        geo = case_geometry(L, H, W, float(c["recess_depth"]), float(c["recess_span"]), float(c["bar_radius"]))
        for name, (size, pos) in geo.items():
            g = self.case_geoms[name]
            self._size[ids, g] = size
            self._gpos[ids, g] = pos
            self._friction[ids, g, 0] = float(c["friction"])
        self._friction[ids, mujoco.mj_name2id(self.env.model, mujoco.mjtObj.mjOBJ_GEOM, "table_top"), 0] = float(
            self.cfg["table"]["friction"])
        self._mass[ids, self.case_body] = mass
        self._inertia[ids, self.case_body] = box_inertia(mass, L, H, W)
        self.extras["case_size"][ids] = torch.stack([W, L, H], -1).float()

    def place(self, ids: torch.Tensor) -> None:
        """Table top at a random height; the case upright on it, inside the spawn square, yaw in range, at
        rest."""
        c, t = self.cfg["case"], self.cfg["table"]
        k = len(ids)
        top = self._uniform(k, t["height"])
        self.mocap_pos[ids, self.table_mocap, 2] = top - self.table_half_z
        sp = c["spawn"]
        xy = torch.stack([self._uniform(k, sp["x"]), self._uniform(k, sp["y"])], -1)
        yaw_max = math.radians(float(sp["yaw_deg"]))
        yaw = self._uniform(k, [-yaw_max, yaw_max])
        z = top + self.extras["case_size"][ids, 2].double() / 2
        self.case.set_pose(ids, pos=torch.cat([xy, z[:, None]], -1), quat=mu.yaw_quat(yaw))
        self.case.set_velocity(ids, lin=torch.zeros(3), ang=torch.zeros(3))
        ex = self.extras
        ex["table_top"][ids] = top.float()
        ex["case_rest_z"][ids] = z.float()
        for key in ("tipped_now", "tipped", "feet_on_floor"):
            ex[key][ids] = False
        for key in ("lift_run", "lift_time", "max_lift", "foot_slide_speed", "airborne_s"):
            ex[key][ids] = 0.0
        ex["first_handle_s"][ids] = math.nan

    def after_reset(self, ids: torch.Tensor) -> None:
        feet = self.env.body_positions(ids)[:, list(self.extras["feet_body"]), :2]
        self.extras["feet_prev_xy"][ids] = feet

    def post_physics(self, s: SimState) -> None:
        """Contacts, tipping, the held-clear timer, first touches, the feet's sliding."""
        ex, c, cfg = self.extras, s.contact_count, self.cfg
        t = s.step.float() * s.dt
        self.track_touch(s, (c["case_robot"] > 0) | (c["lhand_table"] + c["rhand_table"] > 0))
        handle = c["rhand_bar"] > 0
        ex["first_handle_s"] = torch.where(handle & ex["first_handle_s"].isnan(), t, ex["first_handle_s"])
        tipped = case_tilt_cos(s) < math.cos(math.radians(float(cfg["tip_deg"])))
        ex["tipped_now"] = tipped
        ex["tipped"] = ex["tipped"] | tipped
        lift = lift_height(s)
        ex["max_lift"] = torch.maximum(ex["max_lift"], lift)
        clear = (lift >= float(cfg["success_lift_m"])) & (c["case_table"] == 0) & ~tipped
        ex["lift_run"] = torch.where(clear, ex["lift_run"] + s.dt, torch.zeros_like(ex["lift_run"]))
        ex["lift_time"] = torch.maximum(ex["lift_time"], ex["lift_run"])
        on_floor = torch.stack([c[f] > 0 for f in ex["feet"]], -1)
        xy = s.body_pos[:, list(ex["feet_body"]), :2]
        speed = (xy - ex["feet_prev_xy"]).norm(dim=-1) / s.dt
        ex["foot_slide_speed"] = torch.where(on_floor & ex["feet_on_floor"], speed, torch.zeros_like(speed)).max(-1).values
        ex["feet_prev_xy"] = xy.clone()
        ex["feet_on_floor"] = on_floor
        air = ~on_floor.any(-1)
        ex["airborne_s"] = torch.where(air, ex["airborne_s"] + s.dt, torch.zeros_like(ex["airborne_s"]))

    # -------------------------------------------------------------------- metrics
    def estimate_marker(self, s: SimState, estimate: torch.Tensor) -> list[Marker]:
        """The estimated case (pose and size, torso frame, brought to the world) as a box."""
        half = tuple(float(v) / 2 for v in estimate[0, 9:12].clamp_min(0.01))
        return [mdp.torso_frame_box(s, estimate[:, :3], estimate[:, 3:9], half)]

    def step_metrics(self, s: SimState) -> dict[str, torch.Tensor]:
        return {"hand_gap_dist": (hand_frame(s)[0] - handle_gap_point(s)).norm(dim=-1)}

    def episode_metrics(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        ex = self.extras
        held = ex["lift_time"][rows].clone()
        return {"success": (held >= float(self.cfg["success_hold_s"]) - 1e-4).float(),
                "tipped": ex["tipped"][rows].float(), "lift_time": held, "max_lift": ex["max_lift"][rows].clone(),
                "first_touch_s": ex["first_touch_s"][rows].clone(),
                "first_handle_s": ex["first_handle_s"][rows].clone()}

    @classmethod
    def extra_estimate_errors(cls, estimate, target, layout):
        """`full`: the Euclidean norm of the whole 12-D error (position m, 6-D rotation unitless, size m);
        `case_rot_deg`: the angle between the estimated and the true orientation."""
        pos, rot, size = layout["case_pos"], layout["case_rot6d"], layout["case_size"]
        full = torch.cat([estimate[:, pos] - target[:, pos], estimate[:, rot] - target[:, rot],
                          estimate[:, size] - target[:, size]], -1)
        return {"full": full.norm(dim=-1), "case_rot_deg": rotation_angle_deg(estimate[:, rot], target[:, rot])}

    @classmethod
    def eval_metrics(cls, episodes):
        """`success_pct` (held clear of the table: bottom >= 3 cm above the top, not touching it, upright, for
        >= 0.5 s), `tipping_pct` (tilted past 30° at any time); the estimator's errors, each the mean over an
        episode's steps, averaged over episodes: `se_err` (the norm of the 12-D error of position in m, 6-D
        rotation, size in m — our definition of the paper's "SE error (full)", 0.24-0.34 there),
        `pos_err_cm`, `rot_err_deg`, `size_err_cm`; `touch_pct` (episodes touching case or table) and
        `handle_pct` (episodes in which the right hand touched the bar)."""
        out = {"success_pct": 100.0 * float(episodes["success"].mean()),
               "tipping_pct": 100.0 * float(episodes["tipped"].mean())}
        for key, name in (("est_err/full", "se_err"), ("est_err/case_pos_cm", "pos_err_cm"),
                          ("est_err/case_rot_deg", "rot_err_deg"), ("est_err/case_size_cm", "size_err_cm")):
            if key in episodes:
                out[name] = float(episodes[key].mean())
        out["touch_pct"] = 100.0 * float((~episodes["first_touch_s"].isnan()).float().mean())
        out["handle_pct"] = 100.0 * float((~episodes["first_handle_s"].isnan()).float().mean())
        out["max_lift_cm"] = 100.0 * float(episodes["max_lift"].mean())
        return out
