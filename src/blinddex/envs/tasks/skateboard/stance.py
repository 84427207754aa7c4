"""Skateboard's two-foot start: a split stance with both soles on the deck's axis (the mount's end pose), solved
once on the model for `curriculum.start_on_object`'s share of starts that `task.board.on_deck.both_feet` puts on
the deck with both feet.

`solve_split_stance` raises the pelvis of the standing keyframe by the deck's height (less a crouch) and solves each
leg (hip pitch / roll / yaw, knee, ankle pitch / roll) by damped least squares so that its sole lies flat, pointing
forward, over the deck: the left sole `stride / 2` ahead of the standing soles' x, the right one as far behind,
each `half_width` from the pelvis's y (the standing soles are 0.12 m out: on a 0.21 m deck they would hang over
its edges), a `clearance` above the deck's top. The task writes the solved leg joints and the raised pelvis into a
reset row and places the board, straight, under the soles' midpoint; the PD targets hold the pose until the
policy's first action, as for the one-foot start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LEG_JOINTS = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
FRONT_BACK = (("left", +1.0), ("right", -1.0))  # the left sole forward: the right one steps onto the deck first


@dataclass
class SplitStance:
    """A solved split stance: {joint name: qpos offset from the keyframe (rad)} for both legs, the pelvis's rise
    (m), the soles' world positions (2, 3) in the robot's start frame (left, right), and the worst sole's position
    error (m), tilt from flat (deg) and yaw from forward (deg), measured on the returned pose."""

    joints: dict[str, float]
    rise: float
    soles: list[list[float]]
    pos_err: float
    flat_deg: float
    yaw_deg: float


def solve_split_stance(model, keyframe: int, base_qpos_adr: int, feet_body: tuple[int, int], sole_offset,
                       deck_top: float, stride: float, half_width: float, crouch: float, clearance: float = 0.01,
                       iters: int = 400, damping: float = 0.03) -> SplitStance:
    """Solve the split stance on `model` from `keyframe` (see the module docstring); `feet_body` is (left,
    right) ankle-roll bodies, `sole_offset` (3,) the sole's centre in their frames."""
    import mujoco
    import numpy as np

    from blinddex.envs.ik import axis_rows, dls_step

    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, keyframe)
    mujoco.mj_kinematics(model, d)
    off = np.asarray(sole_offset, dtype=float)

    def sole(b):
        return d.xpos[b] + d.xmat[b].reshape(3, 3) @ off

    x0 = float(np.mean([sole(b)[0] for b in feet_body]))
    floor_z = float(np.mean([sole(b)[2] for b in feet_body]))
    y0 = float(d.qpos[base_qpos_adr + 1])
    rise = deck_top + clearance - floor_z - crouch
    d.qpos[base_qpos_adr + 2] += rise
    q0 = d.qpos.copy()

    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    up, fwd = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    joints, targets = {}, []
    for (side, sign), body in zip(FRONT_BACK, feet_body):
        names = [f"{side}_{j}_joint" for j in LEG_JOINTS]
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        qa, da = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
        lo, hi = model.jnt_range[jid].T
        side_y = 1.0 if side == "left" else -1.0
        target = np.array([x0 + sign * stride / 2, y0 + side_y * half_width, deck_top + clearance])
        targets.append((body, target))
        for _ in range(iters):
            mujoco.mj_kinematics(model, d)
            mujoco.mj_comPos(model, d)
            R = d.xmat[body].reshape(3, 3)
            p = d.xpos[body] + R @ off
            mujoco.mj_jac(model, d, jp, jr, p, body)
            # residuals: the sole's centre (m); its normal up and its long axis forward (unit vectors weighted
            # 0.1 m per unit, as the suitcase's plate solve)
            J = np.vstack([jp[:, da], axis_rows(R[:, 2], jr[:, da]), axis_rows(R[:, 0], jr[:, da])])
            e = np.concatenate([target - p, 0.1 * (up - R[:, 2]), 0.1 * (fwd - R[:, 0])])
            d.qpos[qa] = np.clip(d.qpos[qa] + dls_step(J, e, damping), lo, hi)  # <= 0.1 rad a joint
        joints.update({n: float(d.qpos[a] - q0[a]) for n, a in zip(names, qa)})
    mujoco.mj_kinematics(model, d)  # the returned pose, measured
    soles, err, flat, yaw = [], 0.0, 0.0, 0.0
    for body, target in targets:
        R = d.xmat[body].reshape(3, 3)
        p = sole(body)
        soles.append([float(v) for v in p])
        err = max(err, float(np.linalg.norm(target - p)))
        flat = max(flat, math.degrees(math.acos(min(1.0, float(R[2, 2])))))
        yaw = max(yaw, abs(math.degrees(math.atan2(float(R[1, 0]), float(R[0, 0])))))
    return SplitStance(joints, float(rise), soles, err, flat, yaw)
