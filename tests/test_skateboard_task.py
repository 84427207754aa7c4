"""Skateboard task (issue 17, in progress): placement, contacts, success accounting, terminations, the 6-D target."""

from __future__ import annotations

import math

import pytest
import torch
from states import make_state, quat_axis_angle

from blinddex.envs import math_utils as mu
from blinddex.envs.tasks import skateboard as sk


def test_resets_place_the_board_on_its_wheels_in_the_rectangle_clear_of_the_robot(make_skateboard_env):
    env = make_skateboard_env(num_envs=64)
    xs, ys, yaws = [], [], []
    for _ in range(8):
        env.reset()
        s = env.state()
        pos = sk.board_pos_w(s)
        xs.append(pos[:, 0].clone())
        ys.append(pos[:, 1].clone())
        yaws.append(mu.yaw_of_quat(sk.board_quat_w(s)).clone())
        assert torch.all(s.contact_count["board_robot"] == 0)  # never placed touching the robot
        assert torch.all(env.task.board.qvel() == 0)
    x, y, yaw = torch.cat(xs), torch.cat(ys), torch.cat(yaws)
    assert x.min() >= 0.6 and x.max() <= 0.8 and y.min() >= -0.25 and y.max() <= 0.25
    assert x.max() - x.min() > 0.18 and y.max() - y.min() > 0.45
    limit = math.radians(22.5)
    assert yaw.abs().max() <= limit + 1e-6 and yaw.max() > 0.8 * limit and yaw.min() < -0.8 * limit
    # on its wheels: the deck's centre at wheel radius + truck drop + half the deck's thickness, level
    assert torch.allclose(sk.board_pos_w(env.state())[:, 2].double(), torch.tensor(0.03 + 0.07 + 0.0075, dtype=torch.float64))


def test_feet_on_deck_are_seen_by_the_contact_sensors(make_skateboard_env):
    env = make_skateboard_env(num_envs=2)
    env.reset()
    s = env.state()
    left = s.body_pos[0, env.task.extras["feet_body"][0]]
    # row 0: the board moved under the left sole, its deck's top 7.5 mm above the floor the sole stands on (its
    # wheels sink into the floor for this one forward pass); row 1 stays where it was placed
    env.task.board.set_pose(torch.tensor([0]), pos=torch.tensor([[left[0] + 0.04, left[1] + 0.0, 0.0]]),
                            quat=torch.tensor([1.0, 0.0, 0.0, 0.0]))
    env.refresh()
    s = env.state()
    on = torch.stack([s.contact_count[f"board_{f}"] > 0 for f in env.task.extras["feet"]], -1)
    assert on[0].tolist() == [True, False] and on[1].tolist() == [False, False]
    assert s.contact_count["board_robot"][0] == s.contact_count["board_left_ankle_roll_link"][0]  # only the sole
    assert not env.termination_parts(s)["illegal_board_contact"][0]


def _stub(env, n, **kw):
    m = env.model
    s = make_state(n=n, nbody=m.nbody, nq=m.nq, nv=m.nv, extras=env.task.extras, task_state=env.task.state, **kw)
    feet = env.task.extras["feet"]
    z = torch.zeros(n)
    s.contact_count = {feet[0]: z + 4, feet[1]: z + 4, "robot_floor": z + 8, f"board_{feet[0]}": z.clone(),
                       f"board_{feet[1]}": z.clone(), f"boardall_{feet[0]}": z.clone(),
                       f"boardall_{feet[1]}": z.clone(), "board_robot": z.clone()}
    s.contact_force = {f"board_{feet[0]}": z.clone(), f"board_{feet[1]}": z.clone()}
    a = env.task.board.qpos_adr
    s.qpos[:, a : a + 3] = torch.tensor([0.7, 0.0, 0.1075])
    s.qpos[:, a + 3] = 1.0
    env.task.state.board_spawn_xy[:] = torch.tensor([0.7, 0.0])
    return s


def test_success_needs_both_feet_on_the_deck_together_for_two_seconds(make_skateboard_env):
    env = make_skateboard_env(num_envs=4)
    env.reset()
    task, dt = env.task, env.dt
    feet = task.extras["feet"]
    # 2.1 s (105 steps) together; 1.9 s (95 steps); 1.5 s + a break + 1.5 s; one foot only for 3 s
    both = {0: [range(10, 115)], 1: [range(10, 105)], 2: [range(10, 85), range(90, 165)], 3: []}
    single = {3: range(10, 160)}
    for step in range(1, 200):
        s = _stub(env, 4)
        left = torch.tensor([float(any(step in r for r in both[i]) or step in single.get(i, ())) for i in range(4)])
        right = torch.tensor([float(any(step in r for r in both[i])) for i in range(4)])
        s.contact_count[f"board_{feet[0]}"], s.contact_count[f"board_{feet[1]}"] = left, right
        s.contact_count["board_robot"] = left + right
        s.step = torch.full((4,), step)
        task.post_physics(s)
    ep = task.episode_metrics(torch.arange(4))
    assert ep["mount_time"].tolist() == pytest.approx([105 * dt, 95 * dt, 75 * dt, 0.0], abs=1e-4)
    assert ep["success"].tolist() == [1.0, 0.0, 0.0, 0.0]  # the longest unbroken two-foot run counts
    assert ep["first_touch_s"].tolist() == pytest.approx([10 * dt] * 4)
    task.reset(torch.tensor([0]))
    assert task.state.mount_time[0] == 0 and math.isnan(task.state.first_touch_s[0])


def test_each_termination_is_triggered_by_its_condition_only(make_skateboard_env):
    env = make_skateboard_env(num_envs=1)
    env.reset()
    task = env.task
    feet = task.extras["feet"]
    assert not any(bool(v) for v in env.termination_parts(_stub(env, 1)).values())

    def only(name, s):
        parts = env.termination_parts(s)
        assert [k for k, v in parts.items() if bool(v)] == [name]

    only("fall", _stub(env, 1, base_quat=quat_axis_angle([1, 0, 0], math.radians(50))))
    s = _stub(env, 1)
    s.contact_count["board_robot"] = torch.tensor([2.0])  # a shin on the board
    only("illegal_board_contact", s)
    s = _stub(env, 1)
    s.contact_count["board_robot"] = s.contact_count[f"boardall_{feet[1]}"] = torch.tensor([3.0])  # a sole: legal
    assert not env._terminated(s)
    s = _stub(env, 1)  # a foot on a wheel (not the deck): legal too, but not "on the deck"
    s.contact_count["board_robot"] = s.contact_count[f"boardall_{feet[0]}"] = torch.tensor([1.0])
    assert not env._terminated(s)
    s = _stub(env, 1)
    s.contact_count["robot_floor"] = torch.tensor([9.0])
    only("illegal_ground_contact", s)
    s = _stub(env, 1)
    s.contact_force[f"board_{feet[0]}"] = torch.tensor([601.0])
    only("board_force", s)
    s = _stub(env, 1)
    s.qpos[0, task.board.qpos_adr + 1] += 1.01
    only("board_displacement", s)
    s = _stub(env, 1)
    a = task.board.qpos_adr + 3
    s.qpos[0, a : a + 4] = quat_axis_angle([1, 0, 0], math.radians(35))[0].double()  # on its edge
    only("board_tilt", s)
    s.qpos[0, a : a + 4] = quat_axis_angle([1, 0, 0], math.radians(25))[0].double()
    assert not env._terminated(s)
    st = task.state
    for key, value, name in (("deck_slip", 0.51, "board_slip"), ("flight_s", 0.12, "foot_lift")):
        getattr(st, key)[:] = value
        only(name, _stub(env, 1))
        getattr(st, key)[:] = 0.0
    s = _stub(env, 1, step=torch.tensor([200]))  # 4.0 s without touching the board
    only("contact_timing", s)
    st.first_touch_s[:] = 1.2
    assert not env._terminated(s)
    s.step = torch.tensor([199])
    st.first_touch_s[:] = math.nan
    assert not env._terminated(s)


def test_flight_and_deck_slip_are_accounted_from_contacts_and_sole_motion(make_skateboard_env):
    env = make_skateboard_env(num_envs=2)
    env.reset()
    task = env.task
    st, feet = task.state, task.extras["feet"]
    lf, rf = task.extras["feet_body"]
    # row 0 jumps: both feet off everything for 6 steps (0.12 s); row 1 lifts one foot only
    for step in range(1, 8):
        s = _stub(env, 2)
        if step <= 6:
            s.contact_count[feet[0]] = torch.tensor([0.0, 0.0])
            s.contact_count[feet[1]] = torch.tensor([0.0, 4.0])
        task.post_physics(s)
        if step == 5:
            assert st.flight_s.tolist() == pytest.approx([0.1, 0.0])
            assert not env.termination_parts(_stub(env, 2))["foot_lift"].any()  # 0.1 s is allowed
        if step == 6:
            assert env.termination_parts(_stub(env, 2))["foot_lift"].tolist() == [True, False]
    assert st.flight_s.tolist() == [0.0, 0.0]  # landed
    # slip: the left sole on the deck moves 1.2 cm across it in one step (0.6 m/s); row 1's moves with the board
    def on_deck(shift0, board_dx1):
        s = _stub(env, 2)
        s.contact_count[f"board_{feet[0]}"] = torch.tensor([1.0, 1.0])
        s.contact_count[f"boardall_{feet[0]}"] = s.contact_count["board_robot"] = torch.tensor([1.0, 1.0])
        s.body_pos[:, lf] = torch.tensor([[0.7, 0.1 + shift0, 0.12], [0.7 + board_dx1, 0.1, 0.12]])
        s.body_pos[:, rf] = torch.tensor([0.3, -0.1, 0.05])
        s.qpos[1, task.board.qpos_adr] += board_dx1
        task.post_physics(s)
    on_deck(0.0, 0.0)
    assert st.deck_slip.tolist() == [0.0, 0.0]  # the first step on the deck has nothing to compare with
    on_deck(0.012, 0.05)
    assert st.deck_slip.tolist() == pytest.approx([0.6, 0.0], abs=1e-4)
    assert env.termination_parts(_stub(env, 2))["board_slip"].tolist() == [True, False]
    task.reset(torch.tensor([0]))
    assert st.deck_slip[0] == 0 and st.flight_s[0] == 0


def test_rotation_6d_by_hand():
    th = 0.7
    q = mu.yaw_quat(torch.tensor([th]))
    r6 = sk.rotation_6d(q.float())
    assert r6[0].tolist() == pytest.approx([math.cos(th), math.sin(th), 0.0, -math.sin(th), math.cos(th), 0.0],
                                           abs=1e-6)
    q = quat_axis_angle([1, 0, 0], 0.3)  # a roll: the x column stays, the y column tips up
    assert sk.rotation_6d(q)[0].tolist() == pytest.approx([1, 0, 0, 0, math.cos(0.3), math.sin(0.3)], abs=1e-6)


def test_estimator_target_is_the_board_in_the_torso_frame(make_skateboard_env):
    env = make_skateboard_env(num_envs=2)
    env.reset()
    s = env.state()
    pos, quat = s.body_pos[:, env.task.extras["torso_body"]], s.body_quat[:, env.task.extras["torso_body"]]
    rel = mu.quat_rotate_inverse(quat, sk.board_pos_w(s).float() - pos)
    assert torch.allclose(sk.obs_board_pos(s), rel, atol=1e-6)
    # the 6-D part is R_torso^T R_board's first two columns
    bq = sk.board_quat_w(s).float()
    ex = torch.tensor([1.0, 0.0, 0.0]).expand(2, 3)
    assert torch.allclose(sk.obs_board_rot6d(s)[:, :3], mu.quat_rotate_inverse(quat, mu.quat_rotate(bq, ex)), atol=1e-5)


def test_rotation_error_and_pose_error_by_hand():
    yaw = lambda th: sk.rotation_6d(mu.yaw_quat(torch.tensor([th])).float())  # noqa: E731
    assert sk.rotation_angle_deg(yaw(0.3), yaw(0.0)).item() == pytest.approx(math.degrees(0.3), abs=1e-3)
    # an estimate off in scale and orthogonality still names a rotation (Gram-Schmidt): 2x the x column, and a
    # y column leaning on x, is the same yaw
    est = yaw(0.5).clone()
    est[:, :3] *= 2.0
    est[:, 3:] += 0.3 * est[:, :3]
    assert sk.rotation_angle_deg(est, yaw(0.5)).item() == pytest.approx(0.0, abs=0.05)
    layout = {"board_pos": slice(0, 3), "board_rot6d": slice(3, 9)}
    target = torch.cat([torch.tensor([[0.7, 0.0, -0.6]]), yaw(0.0)], -1)
    estimate = torch.cat([torch.tensor([[0.73, 0.04, -0.6]]), yaw(0.1)], -1)
    errs = sk.SkateboardTask.extra_estimate_errors(estimate, target, layout)
    r6 = (yaw(0.1) - yaw(0.0)).norm().item()
    assert errs["pose"].item() == pytest.approx(math.sqrt(0.03**2 + 0.04**2 + r6**2), rel=1e-5)
    assert errs["board_rot_deg"].item() == pytest.approx(math.degrees(0.1), abs=1e-3)
    m = sk.SkateboardTask.eval_metrics({"success": torch.tensor([1.0, 0.0]), "est_err/pose": torch.tensor([0.1, 0.2]),
                                        "est_err/board_pos_cm": torch.tensor([5.0, 7.0]),
                                        "est_err/board_rot_deg": torch.tensor([10.0, 20.0]),
                                        "mount_time": torch.tensor([2.5, 0.0]),
                                        "first_touch_s": torch.tensor([0.4, float("nan")])})
    assert m == pytest.approx({"success_pct": 50.0, "pose_err": 0.15, "pos_err_cm": 6.0, "rot_err_deg": 15.0,
                               "mount_time_s": 1.25, "touch_pct": 50.0})


def test_randomization_ranges_and_the_wheels_keep_their_friction(make_skateboard_env):
    env = make_skateboard_env(num_envs=64, dr=True)
    env.reset()
    task, m = env.task, env.model
    body = task.board_bodies[0]
    scale = task._mass[:, body] / float(task._nominal_mass[0])
    assert scale.min() >= 0.8 - 1e-9 and scale.max() <= 1.2 + 1e-9 and scale.std() > 0.05
    for b_i, b in enumerate(task.board_bodies):  # one scale for every part of a board, inertia with it
        assert torch.allclose(task._mass[:, b], task._nominal_mass[b_i] * scale)
        assert torch.allclose(task._inertia[:, b], task._nominal_inertia[b_i] * scale[:, None])
    deck = task._friction[:, task.deck_geoms[0], 0]
    assert deck.min() >= 0.7 and deck.max() <= 1.2 and deck.std() > 0.05
    for g in task.wheel_geoms:
        assert torch.all(task._friction[:, g, 0] == 0.9)
    stiff = task._stiffness[:, task.tilt_joints[0]]
    assert stiff.min() >= 60.0 - 1e-9 and stiff.max() <= 150.0 + 1e-9
    del m
