"""Suitcase's scene, written with `mujoco.MjSpec` (no asset to download): the table, the case, the hands' plates
and the contact sensors its terms read.

- **Table**: a mocap body (its height is state: set per environment at every reset, never seen by a blind
  actor); a slab without legs (the robot's knees fit under it; a mocap body needs no support).
- **Suitcase**: a free body, a slender drill case standing on its bottom, broad faces towards the robot. Its
  frame: origin at the centre of its bounding box; x through its thickness (the tippy direction), y along its
  length (the handle's bar), z up. Geoms: the lower body below the recess, two end blocks beside the recess,
  and the bar (a capsule) spanning the recess at the top, flush with the top surface. The recess is open
  through both broad faces, so a flat hand can slide under the bar from the front.
- **Hands**: the G1's hand collision capsules are replaced by plain box geoms, flat plates ("plastic
  rectangles") on the wrist-yaw links.

The model is compiled at the case's largest size, so its collision bounding volumes hold every size the task
draws (`case_geometry` and `box_inertia` give a drawn size's geoms and inertia).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:  # the simulator is imported where a scene is built, so the task registry loads without it
    import mujoco

CASE_BODY, CASE_JOINT, TABLE_BODY = "suitcase", "suitcase_joint", "table"
CASE_GEOMS = ("case_lower", "case_end_left", "case_end_right", "case_bar")
HANDS = ("left_wrist_yaw_link", "right_wrist_yaw_link")  # the plates' links: the bar contact, the hand frame
# A hand, for the legal-contact tests (case, table): the wrist-pitch link and the plate below it. The plate
# is 9 cm long; the wrist-pitch capsule (radius 3.5 cm) ends 6.1 cm behind the plate's centre, so with the
# plate centred in the gap of a case over ~12 cm thick (the range is 10-13) the wrist presses the near broad
# face: that is the hand touching the case, not an elbow. (Excluding or shortening the capsule instead would
# let the wrist pass through the case.)
HAND_ROOTS = ("left_wrist_pitch_link", "right_wrist_pitch_link")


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


def add_scene(spec: mujoco.MjSpec, cfg) -> None:
    """The whole scene on the robot's `spec`: table and case, the hands' plates, and the contact sensors: each
    hand (wrist-pitch link and plate, `HAND_ROOTS`) and the case, and the table; the right plate and the bar;
    the whole robot and the case, and the table; the case and the table; the whole robot and the floor."""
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
