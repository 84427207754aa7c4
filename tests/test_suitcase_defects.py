"""Suitcase defects found by the object-task review (issue 35, defects 2-5), each pinned by a test that failed
before its fix: the lift is measured at the case's lowest bottom corner (tilting earns nothing), a centred
insertion with the real arm is a legal hand contact over the whole thickness range, every corner of the spawn
box is within the right hand's reach, and exploration noise does not trip the joint-velocity termination."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch
from conftest import compose_train

from blinddex.envs.tasks import suitcase as sc


def _place(env, rows, pos, quat, table_top):
    """Case pose and table height of `rows`, the model recomputed (contacts, sensors) and the state re-read."""
    t = env.task
    ids = torch.as_tensor(rows)
    t.case.set_pose(ids, pos=torch.as_tensor(pos, dtype=torch.float64), quat=torch.as_tensor(quat, dtype=torch.float64))
    t.case.set_velocity(ids, lin=torch.zeros(3), ang=torch.zeros(3))
    t.mocap_pos[ids, t.table_mocap, 2] = table_top - t.table_half_z
    t.state.table_top[ids] = table_top
    env.sim.forward()
    env._state = None
    return env.state()


def _sized(env, rows, height, thickness, length=0.42):
    """Rows `rows` reset by the task's own randomization at one case size."""
    c = env.task.cfg["case"]
    c["height"], c["thickness"], c["length"] = [height] * 2, [thickness] * 2, [length] * 2
    env._reset_rows(torch.as_tensor(rows))


def _quat_y(angle: float) -> list[float]:
    return [math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0]


# ============================================================================ defect 2: lift by tilting
def test_a_case_tipped_on_its_bottom_edge_earns_no_lift_and_one_lifted_level_does(make_suitcase_env):
    """A 0.30 x 0.12 m case; row 0: tipped 20 deg about its far bottom edge, resting on it (its centre 1.1 cm
    higher than upright); row 1: level, 2 cm above the table. Both with the bar in hand."""
    env = make_suitcase_env(num_envs=2)
    env.reset()
    _sized(env, [0, 1], height=0.30, thickness=0.12)
    top, tilt = 0.5, math.radians(20.0)
    W, _, H = env.task.state.case_size.double().unbind(-1)
    x0 = 0.55
    # the far bottom edge (x0 + W/2, table top) is the pivot: centre = pivot - R_y(tilt) (W/2, 0, -H/2)
    tipped = [x0 + W[0] / 2 - (W[0] / 2 * math.cos(tilt) - H[0] / 2 * math.sin(tilt)), -0.1,
              top + W[0] / 2 * math.sin(tilt) + H[0] / 2 * math.cos(tilt)]
    lifted = [x0, -0.1, top + H[1] / 2 + 0.02]
    s = _place(env, [0, 1], [tipped, lifted], [_quat_y(tilt), [1.0, 0, 0, 0]], top)
    assert float(sc.case_pos_w(s)[0, 2]) - (top + float(H[0]) / 2) > 0.01  # the centre did rise by tilting
    s.contact_count["rhand_bar"] = torch.ones(2)
    lift = sc.rew_lift(s, target_m=0.1)
    assert float(lift[0]) == pytest.approx(0.0, abs=1e-4)
    assert float(lift[1]) == pytest.approx(0.2, abs=1e-3)
    assert sc.lift_height(s).tolist() == pytest.approx([0.0, 0.02], abs=1e-4)  # success and max_lift read this


# ============================================================================ defect 3: a centred insertion
THICKNESSES = (0.10, 0.115, 0.13)


def test_a_centred_insertion_with_the_real_arm_is_a_legal_hand_contact_over_the_thickness_range(make_suitcase_env):
    """The right arm (waist and arm joints solved by damped least squares on the model; the wrist straight,
    pitch and yaw at 0, the hand in line with the forearm as a flat hand slides in) puts the plate flat and
    across the bar at the centre of the gap; for the thickest case the wrist-pitch link's capsule then presses
    the near broad face, which must count as the hand's contact, not an illegal one."""
    n = len(THICKNESSES)
    env = make_suitcase_env(num_envs=n)
    env.reset()
    c = env.task.cfg["case"]
    for row, w in enumerate(THICKNESSES):
        _sized(env, [row], height=0.32, thickness=w)
    x, y, top, H = 0.55, -0.12, 0.5, 0.32
    s = _place(env, list(range(n)), [[x, y, top + H / 2]] * n, [[1.0, 0, 0, 0]] * n, top)
    m = env.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, env.robot.keyframe)
    target = sc.gap_centre(x, y, top, H, float(c["recess_depth"]), float(c["bar_radius"]))
    straight = tuple(j for j in sc.REACH_JOINTS if "wrist_pitch" not in j and "wrist_yaw" not in j)
    fit = sc.solve_plate_pose(m, d, target, hand_offset=env.task.cfg["hand"]["pos"], long_axis=(1.0, 0.0, 0.0),
                              joints=straight)
    assert fit.pos_err < 0.002 and fit.flat_deg < 2.0 and fit.across_deg < 2.0, fit
    robot = np.ones(m.nq, dtype=bool)
    a = env.task.case.qpos_adr
    robot[a : a + 7] = False
    env._qpos[:, torch.as_tensor(robot)] = torch.as_tensor(fit.qpos[robot])
    env.sim.forward()
    env._state = None
    s = env.state()
    centre = sc.hand_frame(s)[0]
    assert torch.allclose(centre, sc.handle_gap_point(s), atol=3e-3)  # the env sees the plate in the gap
    assert torch.equal(env.task.state.case_size[:, 0], torch.tensor(THICKNESSES, dtype=torch.float32))
    # the physical contacts of each row: which robot geoms touch the case
    wrist = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "right_wrist_collision")
    case_geoms = set(env.task.case_geoms.values())
    touching = []
    for row in range(n):
        m_row = env.sim.get_model(row)  # the row's sizes
        d_row = mujoco.MjData(m_row)
        env.sim.get_data(row, d_row)
        mujoco.mj_forward(m_row, d_row)
        pairs = {(int(g1), int(g2)) for g1, g2 in zip(d_row.contact.geom1, d_row.contact.geom2)}
        touching.append(any({wrist, g} & {g1, g2} == {wrist, g} for g1, g2 in pairs for g in case_geoms))
    assert touching == [False, False, True]  # the thickest case meets the wrist (the defect's situation)
    assert float(s.contact_count["rhand_case"][-1]) > 0  # ... counted as the right hand's contact
    assert not sc.term_illegal_case_contact(s).any(), s.contact_count["case_robot"]


# ============================================================================ defect 4: the spawn within reach
def test_every_corner_of_the_configured_spawn_box_is_within_the_right_hands_reach(make_suitcase_env):
    """Pelvis and legs at the standing start; the waist and the right arm solved so the plate lies flat at the
    centre of the gap under the bar, for every corner of spawn x, y, yaw, table height and case size."""
    env = make_suitcase_env(num_envs=1)
    cfg = compose_train("task=suitcase", "variant=blind_nose")["task"]
    rows = sc.spawn_reach(env.model, env.robot.keyframe, cfg)
    assert len(rows) == 2 * 2 * 3 * 2 * 2 * 2 * 2  # x, y, yaw (both limits and 0), table top, H, W, L
    far = {(r["x"], r["y"], r["table_top"], r["height"]): r["pos_err"] for r in rows if not r["reached"]}
    assert not far, "out of reach: " + "; ".join(
        f"x {x:.2f} y {y:+.2f} table {top:.2f} case height {H:.2f}: {100 * err:.1f} cm short"
        for (x, y, top, H), err in sorted(far.items(), key=lambda kv: -kv[1])[:4])


def test_the_reach_solver_reports_a_target_beyond_the_arm_as_out_of_reach(make_suitcase_env):
    """The same solver finds the shortfall of a target 10 cm beyond the farthest reachable point."""
    env = make_suitcase_env(num_envs=1)
    m = env.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, env.robot.keyframe)
    near = sc.solve_plate_pose(m, d, np.array([0.50, -0.12, 0.80]))
    assert near.pos_err < 1e-3 and near.flat_deg < 1.0
    far = sc.solve_plate_pose(m, d, np.array([0.95, -0.12, 0.80]))
    assert 0.05 < far.pos_err < 0.5


def test_the_first_case_reach_puts_the_plate_at_the_gap_plus_the_asked_offset(make_suitcase_env):
    """`first_case_reach`: the gap of the case at spawn.first on the middle heights (by hand from the config), the
    offset added to it, and its joint offsets, applied to the keyframe, put the plate's centre there."""
    env = make_suitcase_env(num_envs=1)
    cfg = compose_train("task=suitcase", "variant=blind_nose")["task"]
    c = cfg["case"]
    x, y = c["spawn"]["first"]
    top, H = sum(cfg["table"]["height"]) / 2, sum(c["height"]) / 2
    gap_z = top + H - (c["recess_depth"] + 2 * c["bar_radius"]) / 2
    m = env.model
    for offset in ((0.0, 0.0, 0.0), (-0.05, 0.0, 0.15)):
        target, fit, joints = sc.first_case_reach(m, env.robot.keyframe, cfg, offset=offset)
        np.testing.assert_allclose(target, np.array([x, y, gap_z]) + offset, atol=1e-12)
        assert fit.pos_err < 2e-3 and set(joints) == set(sc.REACH_JOINTS)
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, env.robot.keyframe)
        for j, dq in joints.items():
            d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]] += dq
        mujoco.mj_kinematics(m, d)
        hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, sc.HANDS[1])
        plate = d.xpos[hand] + d.xmat[hand].reshape(3, 3) @ np.asarray(cfg["hand"]["pos"], float)
        np.testing.assert_allclose(plate, target, atol=2e-3)


# ============================================================================ defect 5: the velocity limit
def test_exploration_noise_does_not_trip_the_joint_velocity_limit_and_a_fast_joint_still_does(make_suitcase_env):
    """N(0, 1) actions (the initial exploration std) for 2 s from standing in 64 envs: no env ends by the
    joint-velocity termination before another ends it; a joint past its own limit still terminates."""
    n = 64
    env = make_suitcase_env(num_envs=n)
    td = env.reset()
    g = torch.Generator().manual_seed(0)
    ended = torch.zeros(n, dtype=torch.bool)
    tripped = torch.zeros(n, dtype=torch.bool)
    for _ in range(int(2.0 / env.dt)):
        td["action"] = torch.randn(n, env.robot.nu, generator=g)
        env.step(td)
        parts = env.termination_parts(env.state())
        tripped |= parts["joint_velocity"] & ~ended
        ended |= torch.stack(list(parts.values())).any(0)
    assert int(tripped.sum()) == 0, f"{int(tripped.sum())} of {n} envs ended by joint_velocity"
    # the limits themselves: each joint just under and just over its own
    params = env.task.cfg["terminations"]["joint_velocity"]
    names = env.robot.joint_names
    limits = sc.joint_velocity_limits(names, **params)
    assert float(limits[names.index("left_knee_joint")]) == 25.0
    assert float(limits[names.index("right_wrist_pitch_joint")]) > 25.0
    s = env.state()
    for j in (names.index("left_knee_joint"), names.index("right_wrist_yaw_joint"),
              names.index("right_shoulder_yaw_joint")):
        s.qd = torch.zeros(2, len(names))
        s.qd[0, j] = float(limits[j]) + 1.0
        s.qd[1, j] = -(float(limits[j]) - 1.0)
        assert sc.term_joint_velocity(s, **params).tolist() == [True, False], names[j]


def test_a_per_joint_velocity_pattern_that_matches_no_joint_is_refused_when_the_env_is_built(make_suitcase_env):
    from blinddex.errors import ConfigError

    terms = compose_train("task=suitcase", "variant=blind_nose")["task"]["terminations"]
    terms["joint_velocity"] = {"max_qd": 25.0, "per_joint": {".*_wirst_.*": 45.0}}
    with pytest.raises(ConfigError, match=r"'\.\*_wirst_\.\*' matches no joint; the joints: left_hip_pitch_joint"):
        make_suitcase_env(num_envs=1, terminations=terms)
    terms["joint_velocity"] = {"max_qd": 25.0, "per_joint": {"(": 45.0}}
    with pytest.raises(ConfigError, match="is not a regular expression"):
        make_suitcase_env(num_envs=1, terminations=terms)
