"""Suitcase task (issue 18): the case tips when pushed high and slides when pushed low, its handle takes a box
hand, +VS scales the actuator force by exactly alpha, terminations, tipping and success accounting."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch
from states import make_state, quat_axis_angle

from blinddex.envs import math_utils as mu
from blinddex.envs.tasks import suitcase as sc


@pytest.fixture(scope="module")
def task_cfg():
    from conftest import compose_train

    return compose_train("task=suitcase", "variant=blind_nose")["task"]


def _scene(task_cfg, extra=None):
    """Floor, table (top at 0.5 m) and the case (its largest size, mass 3 kg) standing at (0.5, 0) — no robot."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.005
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], contype=1,
                            conaffinity=3)
    sc.add_table_and_case(spec, task_cfg)
    if extra is not None:
        extra(spec)
    m = spec.compile()
    d = mujoco.MjData(m)
    table = m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, sc.TABLE_BODY)]
    half = float(task_cfg["table"]["thickness"]) / 2
    d.mocap_pos[table] = [d.mocap_pos[table][0], 0.0, 0.5 - half]
    H = float(max(task_cfg["case"]["height"]))
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, sc.CASE_JOINT)
    a = m.jnt_qposadr[j]
    d.qpos[a : a + 7] = [0.5, 0.0, 0.5 + H / 2, 1, 0, 0, 0]
    mujoco.mj_forward(m, d)
    return m, d, a


def _tilt_deg(d, a) -> float:
    q = torch.tensor(d.qpos[a + 3 : a + 7], dtype=torch.float32)[None]
    up = mu.quat_rotate(q, torch.tensor([[0.0, 0.0, 1.0]]))
    return math.degrees(math.acos(float(up[0, 2].clamp(-1, 1))))


@pytest.mark.parametrize("where", ["top", "low"])
def test_a_push_at_the_top_edge_tips_the_case_and_the_same_push_low_slides_it(task_cfg, where):
    m, d, a = _scene(task_cfg)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, sc.CASE_BODY)
    W, H = (float(max(task_cfg["case"][k])) for k in ("thickness", "height"))
    force = np.array([20.0, 0.0, 0.0])  # 20 N towards +x on the near broad face, for 0.25 s
    arm = np.array([-W / 2, 0.0, H / 2 if where == "top" else -H / 2 + 0.02])  # from the centre of mass
    x0 = d.qpos[a]
    for step in range(300):  # 1.5 s
        d.xfrc_applied[b] = np.concatenate([force, np.cross(arm, force)]) if step < 50 else 0.0
        mujoco.mj_step(m, d)
    if where == "top":  # tipping needs 5.5 N at the top (m g W/2 over H); sliding 14.7 N (mu m g)
        assert _tilt_deg(d, a) > 60.0
    else:
        assert _tilt_deg(d, a) < 3.0
        assert d.qpos[a] - x0 > 0.03  # slid several cm


def test_the_handle_takes_a_flat_box_hand_and_a_lift_raises_the_case_clear(task_cfg):
    """A mocap plate of the hand's size, flat, slides under the bar from the front and rises 12 cm."""
    half = [float(v) for v in task_cfg["hand"]["half_size"]]
    H = float(max(task_cfg["case"]["height"]))
    c = task_cfg["case"]
    gap_z = 0.5 + H - (float(c["recess_depth"]) + 2 * float(c["bar_radius"])) / 2

    def plate(spec):
        body = spec.worldbody.add_body(name="plate", mocap=True, pos=[0.2, 0.0, gap_z],
                                       quat=[math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0])  # thin axis up
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=half, contype=1, conaffinity=1)

    m, d, a = _scene(task_cfg, plate)
    p = m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "plate")]
    z_rest = d.qpos[a + 2]
    for step in range(100):  # insertion: 0.3 m in 0.5 s, to the case's centre line
        d.mocap_pos[p] = [0.2 + 0.3 * (step + 1) / 100, 0.0, gap_z]
        mujoco.mj_step(m, d)
    assert abs(d.qpos[a] - 0.5) < 0.01 and _tilt_deg(d, a) < 2.0  # slid in without pushing the case
    for step in range(200):  # lift: 12 cm in 1 s
        d.mocap_pos[p] = [0.5, 0.0, gap_z + 0.12 * (step + 1) / 200]
        mujoco.mj_step(m, d)
    for _ in range(40):
        mujoco.mj_step(m, d)
    assert d.qpos[a + 2] - z_rest > 0.08  # hanging from the bar, well clear of the table
    assert _tilt_deg(d, a) < 5.0


def test_resets_place_the_case_on_the_table_inside_the_square_with_its_drawn_size(make_suitcase_env):
    env = make_suitcase_env(num_envs=64)
    xs, ys, yaws, tops = [], [], [], []
    for _ in range(6):
        env.reset()
        s = env.state()
        st = env.task.state
        pos = sc.case_pos_w(s).float()
        xs.append(pos[:, 0])
        ys.append(pos[:, 1])
        yaws.append(mu.yaw_of_quat(sc.case_quat_w(s)))
        tops.append(st.table_top.clone())
        assert torch.all(s.contact_count["case_robot"] == 0) and torch.all(s.contact_count["table_robot"] == 0)
        assert torch.allclose(pos[:, 2], st.table_top + st.case_size[:, 2] / 2, atol=1e-5)  # on the top
        size = st.case_size
        assert size[:, 0].min() >= 0.10 and size[:, 0].max() <= 0.13 and size[:, 1].min() >= 0.38
        assert size[:, 2].max() <= 0.35 and size.std(0).min() > 0.005
        # the simulated geometry is the drawn one: the lower body's half-extents follow the size
        g = env.task.case_geoms["case_lower"]
        assert torch.allclose(env.task._size[:, g, 0].float(), size[:, 0] / 2)
        assert torch.allclose(env.task._size[:, g, 1].float(), size[:, 1] / 2)
        # the body's inertia is a solid box of the drawn size and mass (case axes: x thickness, y length, z height)
        b = env.task.case_body
        mass = env.task._mass[:, b]
        assert torch.allclose(env.task._inertia[:, b], sc.box_inertia(mass, size[:, 1].double(), size[:, 2].double(),
                                                                     size[:, 0].double()), rtol=1e-5)
        assert mass.std() > 0.1
        # never overhanging the table's near edge (x = 0.26): the footprint's nearest corner
        yaw = yaws[-1]
        reach = (size[:, 0] / 2 * yaw.cos().abs() + size[:, 1] / 2 * yaw.sin().abs())
        assert torch.all(pos[:, 0] - reach > 0.26) and torch.all(pos[:, 0] + reach < 0.26 + 0.7)  # both edges
    x, y, yaw, top = torch.cat(xs), torch.cat(ys), torch.cat(yaws), torch.cat(tops)
    assert x.min() >= 0.48 and x.max() <= 0.68 and y.min() >= -0.15 and y.max() <= 0.05  # conf/task/suitcase.yaml
    assert x.max() - x.min() > 0.18 and y.max() - y.min() > 0.18
    assert yaw.abs().max() <= math.radians(45) + 1e-5 and yaw.max() > math.radians(38) and yaw.min() < -math.radians(38)
    assert top.min() >= 0.50 and top.max() <= 0.55 and top.std() > 0.01
    masses = env.task._mass[:, env.task.case_body]
    assert masses.min() >= 2.0 and masses.max() <= 4.0


@pytest.mark.parametrize("dr", [False, True], ids=["nominal", "motor_strength_randomized"])
def test_variable_stiffness_scales_the_actuator_force_by_exactly_alpha(make_suitcase_env, dr):
    env = make_suitcase_env("blind_vs_nose", num_envs=3, dr=dr)
    env.reset()
    assert env.action_spec.shape[-1] == 58
    nu = env.robot.nu
    alpha = torch.tensor([0.1, 0.5, 1.0])
    g = torch.Generator().manual_seed(0)
    action = torch.cat([0.3 * torch.randn(3, nu, generator=g), torch.logit(alpha)[:, None].expand(3, nu)], -1)
    td = env.reset()
    td["action"] = action
    env.step(td)
    strength = env.dr.strength  # (3, 29): 1 without randomization, U[0.9, 1.1] with it
    assert torch.all(strength == 1.0) if not dr else (strength.min() >= 0.9 and strength.std() > 0.01)
    kp = torch.as_tensor(env.robot.kp, dtype=torch.float64) * strength
    kd = torch.as_tensor(env.robot.kd, dtype=torch.float64) * strength
    assert torch.allclose(env.dr.gain[:, :, 0], alpha.double()[:, None] * kp)
    assert torch.allclose(env.dr.bias[:, :, 1], -alpha.double()[:, None] * kp)
    assert torch.allclose(env.dr.bias[:, :, 2], -alpha.double()[:, None] * kd)
    # the force MuJoCo computes at the current state: alpha [Kp (q_des - q) - Kd qd], clamped to the effort
    env.sim.forward()
    q = env._qpos[:, env._qpos_idx]
    qd = env._qvel[:, env._qvel_idx]
    q_des = env._ctrl
    effort = torch.as_tensor(env.robot.effort, dtype=torch.float64)
    expected = (alpha.double()[:, None] * (kp * (q_des - q) - kd * qd)).clamp(-effort, effort)
    assert torch.allclose(env._actuator_force, expected, atol=1e-9)
    assert not torch.allclose(expected[0], expected[2])  # alpha mattered
    # the position part alone drives q_des (the gain logits are not targets)
    assert torch.allclose(q_des.float(), env.q_default + env.action_scale * action[:, :nu])
    # a reset restores the row's full (randomized) gains: alpha does not leak into the next episode
    env._reset_rows(torch.tensor([0]))
    assert torch.allclose(env.dr.gain[0, :, 0], torch.as_tensor(env.robot.kp, dtype=torch.float64) * env.dr.strength[0])


def test_fixed_stiffness_variants_keep_29_actions_and_nominal_gains(make_suitcase_env):
    env = make_suitcase_env("blind_nose", num_envs=2)
    assert env.action_spec.shape[-1] == 29 and not env.variable_stiffness
    td = env.reset()
    td["action"] = torch.ones(2, 29)
    env.step(td)
    m = env.model  # no per-env gains were made: the model's are the configured ones
    assert env.dr.gain is None
    assert np.allclose(m.actuator_gainprm[:29, 0], env.robot.kp) and np.allclose(-m.actuator_biasprm[:29, 2], env.robot.kd)


def _stub(env, n, **kw):
    m = env.model
    s = make_state(n=n, nbody=m.nbody, nq=m.nq, nv=m.nv, extras=env.task.extras, task_state=env.task.state,
                   **kw)
    feet = env.task.extras["feet"]
    z = torch.zeros(n)
    s.contact_count = {feet[0]: z + 4, feet[1]: z + 4, "robot_floor": z + 8, "lhand_case": z.clone(),
                       "rhand_case": z.clone(), "lhand_table": z.clone(), "rhand_table": z.clone(),
                       "rhand_bar": z.clone(), "case_robot": z.clone(), "table_robot": z.clone(),
                       "case_table": z + 4}
    st = env.task.state
    st.table_top[:] = 0.5
    st.case_size[:] = torch.tensor([0.12, 0.4, 0.32])
    a = env.task.case.qpos_adr
    s.qpos[:, a : a + 3] = torch.tensor([0.5, -0.1, 0.5 + 0.16])
    s.qpos[:, a + 3] = 1.0
    return s


def test_each_termination_is_triggered_by_its_condition_only(make_suitcase_env):
    env = make_suitcase_env(num_envs=1)
    env.reset()
    task = env.task
    feet = task.extras["feet"]

    def parts(s):  # the terms read the task's state as post_physics left it
        task.post_physics(s)
        return [k for k, v in env.termination_parts(s).items() if bool(v)]

    assert parts(_stub(env, 1)) == []
    assert parts(_stub(env, 1, base_quat=quat_axis_angle([0, 1, 0], math.radians(50)))) == ["fall"]
    for step in range(6):  # both feet off the floor: 0.1 s is allowed, the sixth step (0.12 s) ends it
        s = _stub(env, 1)
        s.contact_count[feet[0]] = s.contact_count[feet[1]] = torch.tensor([0.0])
        s.contact_count["robot_floor"] = torch.tensor([0.0])
        assert parts(s) == ([] if step < 5 else ["feet_off_ground"]), step
    parts(_stub(env, 1))
    assert task.state.airborne_s[0] == 0.0  # landed
    s = _stub(env, 1)
    s.qd = torch.zeros(1, 29)
    s.qd[0, 3] = 26.0  # the left knee (limit 25; the wrists', shoulders' and hip yaws' are higher)
    assert parts(s) == ["joint_velocity"]
    s = _stub(env, 1)
    a = task.case.qpos_adr
    s.qpos[0, a + 3 : a + 7] = quat_axis_angle([0, 1, 0], math.radians(35))[0].double()
    assert parts(s) == ["suitcase_tilt"]
    s = _stub(env, 1)
    s.qpos[0, a + 2] = 0.45
    assert parts(s) == ["suitcase_drop"]
    s = _stub(env, 1)
    s.contact_count["table_robot"] = torch.tensor([1.0])  # a knee under the table
    assert parts(s) == ["illegal_table_contact"]
    s = _stub(env, 1)
    s.contact_count["table_robot"] = s.contact_count["lhand_table"] = torch.tensor([2.0])  # a hand: legal
    assert parts(s) == []
    s = _stub(env, 1)
    s.contact_count["case_robot"] = torch.tensor([1.0])  # an elbow on the case
    assert parts(s) == ["illegal_case_contact"]
    s = _stub(env, 1)
    s.contact_count["case_robot"] = s.contact_count["rhand_case"] = torch.tensor([1.0])
    assert parts(s) == []
    s = _stub(env, 1)
    s.contact_count["robot_floor"] = torch.tensor([9.0])
    assert parts(s) == ["illegal_ground_contact"]
    # foot sliding: a foot on the floor moves 1.2 cm, then 2.4 cm, between two steps (0.6, 1.2 m/s)
    lf = task.extras["feet_body"][0]
    task.state.feet_prev_xy[0, 0] = torch.tensor([0.0, 0.1])
    s = _stub(env, 1)
    s.body_pos[0, lf] = torch.tensor([0.0, 0.1, 0.03])
    assert parts(s) == []
    s = _stub(env, 1)
    s.body_pos[0, lf] = torch.tensor([0.012, 0.1, 0.03])
    assert parts(s) == []  # 0.6 m/s: under the 1 m/s limit
    assert task.state.foot_slide_speed[0].item() == pytest.approx(0.6, abs=1e-4)
    s = _stub(env, 1)
    s.body_pos[0, lf] = torch.tensor([0.036, 0.1, 0.03])
    assert parts(s) == ["foot_slide"]  # 1.2 m/s
    assert task.state.foot_slide_speed[0].item() == pytest.approx(1.2, abs=1e-4)


def test_success_needs_the_case_held_clear_for_half_a_second_and_tipping_is_remembered(make_suitcase_env):
    env = make_suitcase_env(num_envs=4)
    env.reset()
    task, dt = env.task, env.dt
    a = task.case.qpos_adr
    # row 0: lifted 5 cm for 0.6 s; row 1: for 0.4 s; row 2: lifted only 2 cm for 1 s; row 3: tips at step 30
    for step in range(1, 100):
        s = _stub(env, 4)
        s.step = torch.full((4,), step)
        lift = torch.tensor([0.05 if 10 <= step < 40 else 0.0, 0.05 if 10 <= step < 30 else 0.0,
                             0.02 if 10 <= step < 60 else 0.0, 0.0])
        s.qpos[:, a + 2] += lift.double()
        s.contact_count["case_table"] = (lift == 0).float() * 4
        s.contact_count["rhand_bar"] = (lift > 0).float()
        if 30 <= step < 35:
            s.qpos[3, a + 3 : a + 7] = quat_axis_angle([1, 0, 0], math.radians(40))[0].double()
        task.post_physics(s)
    ep = task.episode_metrics(torch.arange(4))
    assert ep["lift_time"].tolist() == pytest.approx([30 * dt, 20 * dt, 0.0, 0.0], abs=1e-4)
    assert ep["success"].tolist() == [1.0, 0.0, 0.0, 0.0]
    assert ep["tipped"].tolist() == [0.0, 0.0, 0.0, 1.0]  # remembered after it stood up again
    assert ep["max_lift"].tolist() == pytest.approx([0.05, 0.05, 0.02, 0.0], abs=1e-4)
    assert ep["first_handle_s"].tolist()[:3] == pytest.approx([10 * dt] * 3) and math.isnan(ep["first_handle_s"][3])
    m = sc.SuitcaseTask.eval_metrics({**ep, "est_err/full": torch.tensor([0.2, 0.3, 0.4, 0.5])})
    assert m["success_pct"] == 25.0 and m["tipping_pct"] == 25.0 and m["se_err"] == pytest.approx(0.35)
    assert m["handle_pct"] == 75.0


def test_under_bar_counts_a_plate_touching_the_bar_from_below_not_one_resting_on_it(make_suitcase_env):
    """`under_bar_s` adds the control steps in which the right plate touches the bar with its centre below the
    bar's axis (an inserted hand: the gap's centre, 3.1 cm under the case's top), not those in which it rests on
    the bar's top (0.6 cm over it) or sits under it without touching; `under_bar_pct` counts such episodes; the
    handle-contact reward's `from_below` switch pays the same steps."""
    env = make_suitcase_env(num_envs=3)
    env.reset()
    task, dt = env.task, env.dt
    b, off = task.extras["right_hand_body"], task.extras["hand_offset"]
    top = 0.5 + 0.32  # _stub: the table top at 0.5, a 0.32 m case: its top (the bar's) at 0.82, centre x 0.5
    for _ in range(10):
        s = _stub(env, 3)
        s.body_quat[:, b] = torch.tensor([1.0, 0.0, 0.0, 0.0])
        # rows 0, 2: the plate centre at the gap's centre; row 1: resting on the bar's top
        plate = torch.tensor([[0.5, -0.1, top - 0.031], [0.5, -0.1, top + 0.006], [0.5, -0.1, top - 0.031]])
        s.body_pos[:, b] = plate - off
        s.contact_count["rhand_bar"] = torch.tensor([1.0, 1.0, 0.0])
        task.post_physics(s)
    assert sc.rew_handle_contact(s).tolist() == [1.0, 1.0, 0.0]
    assert sc.rew_handle_contact(s, from_below=True).tolist() == [1.0, 0.0, 0.0]  # the switch pays the inserted only
    ep = task.episode_metrics(torch.arange(3))
    assert ep["under_bar_s"].tolist() == pytest.approx([10 * dt, 0.0, 0.0], abs=1e-5)
    m = sc.SuitcaseTask.eval_metrics(ep)
    assert m["under_bar_pct"] == pytest.approx(100 / 3) and m["under_bar_s"] == pytest.approx(10 * dt / 3, abs=1e-5)


def test_lift_load_pays_the_share_of_the_weight_taken_off_the_table_from_under_the_bar(make_suitcase_env):
    """`lift_load`: with the plate under the bar, 1 - |table force| / (m g) clipped to [0, 1] (hand arithmetic: a
    3 kg case, 29.43 N; the table carrying 22.07 N pays 0.25, 0 N (clear) pays 1, 40 N (pressed down) pays 0); 0
    for a plate resting on the bar's top whatever the force."""
    env = make_suitcase_env(num_envs=4)
    env.reset()
    task = env.task
    b, off = task.extras["right_hand_body"], task.extras["hand_offset"]
    s = _stub(env, 4)
    task.state.case_mass[:] = 3.0
    s.body_quat[:, b] = torch.tensor([1.0, 0.0, 0.0, 0.0])
    under, on_top = torch.tensor([0.5, -0.1, 0.82 - 0.031]), torch.tensor([0.5, -0.1, 0.82 + 0.006])
    s.body_pos[:, b] = torch.stack([under, under, under, on_top]) - off
    s.contact_count["rhand_bar"] = torch.ones(4)
    s.contact_force = {"case_table": torch.tensor([22.0725, 0.0, 40.0, 0.0])}
    assert sc.rew_lift_load(s).tolist() == pytest.approx([0.25, 1.0, 0.0, 0.0], abs=1e-5)


def test_the_estimator_target_is_the_case_pose_and_size_in_the_torso_frame(make_suitcase_env):
    env = make_suitcase_env(num_envs=2)
    env.reset()
    s = env.state()
    tb = env.task.extras["torso_body"]
    pos, quat = s.body_pos[:, tb], s.body_quat[:, tb]
    assert torch.allclose(sc.obs_case_pos(s), mu.quat_rotate_inverse(quat, sc.case_pos_w(s).float() - pos), atol=1e-6)
    target = env.newest_frame("estimator_target")
    assert target.shape[-1] == 12
    assert torch.allclose(target[:, 9:12], env.task.state.case_size)
    layout = env.estimator_target_layout
    est = target.clone()
    est[:, 0] += 0.03
    est[:, 9] += 0.04
    errs = sc.SuitcaseTask.extra_estimate_errors(est, target, layout)
    assert errs["full"].tolist() == pytest.approx([0.05, 0.05], abs=1e-6)  # sqrt(0.03^2 + 0.04^2)
    assert errs["case_rot_deg"].tolist() == pytest.approx([0.0, 0.0], abs=0.05)


def test_vs_actor_starts_its_gain_logits_at_the_configured_mean():
    from conftest import TINY

    from blinddex.algos.ppo import init_action_bias, make_networks

    nets = make_networks(10, 12, 58, TINY)
    last = [m for m in nets.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
    before = last.bias[:29].clone()
    init_action_bias(nets, 29, 2.0)
    assert torch.equal(last.bias[:29], before) and torch.all(last.bias[29:] == 2.0)
    with torch.no_grad():  # a zero input (the normalizer's mean): the logits' mean sits near 2, alpha ~0.88
        from tensordict import TensorDict

        loc = nets.actor(TensorDict({"policy": torch.zeros(1, 10)}, [1]))["loc"]
    assert torch.sigmoid(loc[0, 29:]).mean().item() == pytest.approx(0.88, abs=0.05)
