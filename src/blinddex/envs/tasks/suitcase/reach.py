"""Suitcase's reach: can the right hand's plate lie flat in the gap under the bar from the standing start? A
damped-least-squares solve of the waist and right arm on the model (`solve_plate_pose`) and its sweep over the
corners of the configured spawn box (`spawn_reach`), and the pose that reaches a point near the gap of the case
at the spawn's first place (`first_case_reach`), for the tests and scripts/suitcase_reach.py, suitcase_hold_pose.py;
the task's training does not use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from blinddex.envs.tasks.suitcase.scene import HANDS

if TYPE_CHECKING:
    import numpy as np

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

    from blinddex.envs.ik import axis_rows, dls_step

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
            rows.append(axis_rows(thin, jr[:, da]))
            errs.append(0.1 * (sign * up - thin))
            if axis is not None:
                rows.append(axis_rows(long, jr[:, da]))
                errs.append(0.1 * (axis - long))
            J, e = np.vstack(rows), np.concatenate(errs)
            d.qpos[qa] = np.clip(d.qpos[qa] + dls_step(J, e, damping), lo, hi)  # <= 0.1 rad a joint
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


def first_case_reach(model, keyframe: int, cfg, offset=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, PlateFit, dict[str, float]]:
    """The plate flat at the gap of a case at `case.spawn.first`, unrotated (its long axis across the bar), on a
    table and with a case height at the middle of their ranges, moved by `offset` (3,) (m, world frame), the robot at
    `keyframe`: (the target (3,), its fit, {reach joint: offset from the keyframe's qpos (rad)})."""
    import mujoco
    import numpy as np

    c, mid = cfg["case"], (lambda r: 0.5 * (float(r[0]) + float(r[1])))
    x, y = (float(v) for v in c["spawn"]["first"])
    gap = gap_centre(x, y, mid(cfg["table"]["height"]), mid(c["height"]), float(c["recess_depth"]),
                     float(c["bar_radius"]))
    target = gap + np.asarray(offset, float)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, keyframe)
    q0 = data.qpos.copy()
    fit = solve_plate_pose(model, data, target, hand_offset=cfg["hand"]["pos"], long_axis=np.array([1.0, 0.0, 0.0]))
    joints = {}
    for j in REACH_JOINTS:
        a = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
        joints[j] = float(fit.qpos[a] - q0[a])
    return target, fit, joints
