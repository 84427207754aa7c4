"""Football: ball physics, placement, contact accounting, terminations, terms, evaluation metrics."""

from __future__ import annotations

import math

import pytest
import torch
from states import make_state, quat_axis_angle

from blinddex.envs import math_utils as mu
from blinddex.envs.tasks import football as fb

G = 9.81


def _isolate_ball(env, x=-3.5, z=None, vel=(0, 0, 0, 0, 0, 0)):
    """Put every env's ball far behind the robot (nothing to hit), with a given velocity."""
    r = float(env.task_cfg["ball"]["radius"])
    vel = torch.tensor(vel, dtype=torch.float64)
    env.task.ball.set_pose(pos=torch.tensor([x, 0.0, r if z is None else z]), quat=torch.tensor([1.0, 0.0, 0.0, 0.0]))
    env.task.ball.set_velocity(lin=vel[:3], ang=vel[3:])
    env.refresh()


def test_ball_model_is_a_size5_shell(make_football_env):
    env = make_football_env(num_envs=8, dr=True)
    t, r = env.task, 0.11
    mass = t._mass[:, t.ball_body]
    assert mass.min() >= 0.41 and mass.max() <= 0.45 and mass.std() > 0.002
    assert torch.allclose(t._inertia[:, t.ball_body], (2.0 / 3.0 * mass * r * r)[:, None].expand(-1, 3))
    assert env.model.geom_size[t.ball_geom, 0] == pytest.approx(r)
    fr = t._friction[:, t.ball_geom]
    assert fr[:, 0].min() >= 0.5 and fr[:, 0].max() <= 0.8 and fr[:, 0].std() > 0.01  # its own, not the floor's
    assert fr[:, 2].min() >= 0.001 and fr[:, 2].max() <= 0.005
    # the robot model is unchanged by the ball (33.34 kg G1)
    robot_mass = env.dr.body_mass[:, 1 : t.ball_body].sum(-1) if t.ball_body > 1 else None
    assert robot_mass is not None and robot_mass.mean() == pytest.approx(33.34, rel=0.05)


def test_ball_rolls_without_sliding_and_slows_by_rolling_friction(make_football_env):
    env = make_football_env(num_envs=6)
    env.reset()
    r, v0 = 0.11, 1.0
    _isolate_ball(env, vel=(v0, 0, 0, 0, v0 / r, 0))  # rolling along +x: v_x = w_y r
    assert not env.sim.step(200).any()  # 1 s
    env.refresh(forward=False)
    v = env.task.ball.qvel()[:, 0].float()
    w_world = fb.ball_ang_vel_w(env.state())
    # still rolling, not sliding: MuJoCo's soft friction lets the contact creep by a few % under rolling resistance
    assert torch.allclose(v, w_world[:, 1] * r, rtol=0.05, atol=0.01)
    assert torch.all(env.task.ball.qvel()[:, 1].abs() < 1e-3)  # straight line
    mu_roll = env.task._friction[:, env.task.ball_geom, 2].float()
    decel = mu_roll * G / (r * (1.0 + 2.0 / 3.0))  # rolling resistance on a hollow ball
    assert torch.all(v < v0) and torch.all(v > 0.5)
    assert torch.allclose(v0 - v, decel, rtol=0.3, atol=0.03)


def test_a_sliding_ball_starts_to_roll(make_football_env):
    env = make_football_env(num_envs=4)
    env.reset()
    r, v0 = 0.11, 1.5
    _isolate_ball(env, vel=(v0, 0, 0, 0, 0, 0))  # launched without spin: friction spins it up
    assert not env.sim.step(100).any()  # 0.5 s
    env.refresh(forward=False)
    v = env.task.ball.qvel()[:, 0].float()
    w = fb.ball_ang_vel_w(env.state())[:, 1]
    assert torch.allclose(v, w * r, rtol=0.05, atol=0.01)
    # a shell keeps v0 / (1 + 2/3) = 0.6 v0 once rolling (minus a little rolling resistance)
    assert torch.all(v < 0.6 * v0 + 0.02) and torch.all(v > 0.6 * v0 - 0.2)


def test_ball_bounces(make_football_env):
    """Restitution (from the rebound height) lies in the documented 0.25-0.65 for the configured damping."""
    env = make_football_env(num_envs=6)
    env.reset()
    h0, r = 0.8, 0.11
    _isolate_ball(env, z=h0)
    z = []
    for _ in range(160):  # 0.8 s: the drop and the first rebound's peak
        assert not env.sim.step(1).any()
        z.append(env.task.ball.qpos()[:, 2].clone())
    z = torch.stack(z)
    low = z.argmin(0)
    peak = torch.stack([z[i:, k].max() for k, i in enumerate(low.tolist())])
    e = ((peak - r) / (h0 - r)).sqrt()
    assert torch.all(e > 0.25) and torch.all(e < 0.65), e
    damp = env.task._solref[:, env.task.ball_geom, 1]
    assert damp.min() >= 0.25 and damp.max() <= 0.4
    # less damping bounces higher
    order = damp.argsort()
    assert e[order[0]] > e[order[-1]]


def test_resets_place_the_ball_at_rest_inside_the_rectangle_and_cover_it(make_football_env):
    env = make_football_env(num_envs=64)
    xs, ys = [], []
    for _ in range(12):
        env.reset()
        s = env.state()
        xs.append(env.task.ball.qpos()[:, 0].clone())
        ys.append(env.task.ball.qpos()[:, 1].clone())
        assert torch.allclose(env.task.ball.qpos()[:, 2], torch.tensor(0.11, dtype=torch.float64))
        assert torch.all(env.task.ball.qvel() == 0)
        assert torch.all(s.contact_count["ball_robot"] == 0)  # never placed touching the robot
    x, y = torch.cat(xs), torch.cat(ys)
    assert x.min() >= 0.27 and x.max() <= 0.57 and y.min() >= -0.32 and y.max() <= 0.08
    cells = set(zip(((x - 0.27) / 0.1).floor().clamp(0, 2).int().tolist(),
                    ((y + 0.32) / 0.4 * 3).floor().clamp(0, 2).int().tolist()))
    assert len(cells) == 9  # every third of the rectangle in both directions
    assert x.max() - x.min() > 0.28 and y.max() - y.min() > 0.37
    # the rectangle is in front of the right foot: centred on its line, clear of its toe
    right = env.state().body_pos[:, env.task.extras["kick_foot_body"]]
    assert right[:, 1].mean() == pytest.approx(-0.12, abs=0.01)


def test_contact_sensors_see_the_right_foot_and_illegal_parts(make_football_env):
    env = make_football_env(num_envs=2)
    env.reset()
    s = env.state()
    for row, foot in ((0, "kick_foot_body"), (1, "support_foot_body")):
        p = s.body_pos[row, env.task.extras[foot]]  # the ball on the floor, pressed against that foot's toe
        env.task.ball.set_pose(torch.tensor([row]), pos=torch.tensor([[p[0] + 0.20, p[1], 0.11]]))
    env.refresh()
    s = env.state()
    count = s.contact_count
    assert count["ball_kick_foot"][0] > 0 and count["ball_robot"][0] == count["ball_kick_foot"][0]
    assert count["ball_kick_foot"][1] == 0 and count["ball_robot"][1] > 0
    parts = env.termination_parts(s)
    assert parts["illegal_ball_contact"].tolist() == [False, True]


def _constructed(env, **kw):
    m = env.model
    s = make_state(n=1, nbody=m.nbody, nq=m.nq, nv=m.nv, extras=env.task.extras, task_state=env.task.state, **kw)
    feet = env.task.extras["feet"]
    s.contact_count = {feet[0]: torch.tensor([4.0]), feet[1]: torch.tensor([4.0]), "robot_floor": torch.tensor([8.0]),
                       "ball_kick_foot": torch.tensor([0.0]), "ball_robot": torch.tensor([0.0])}
    s.contact_force = {"ball_kick_foot": torch.tensor([0.0])}
    a = env.task.ball_qpos_adr
    s.qpos[0, a : a + 3] = torch.tensor([0.3, -0.1, 0.11])
    s.qpos[0, a + 3] = 1.0
    env.task.state.ball_spawn_xy[:] = torch.tensor([0.3, -0.1])
    env.task.state.support_foot_start_xy[:] = torch.tensor([0.0, 0.12])
    s.body_pos[0, env.task.extras["support_foot_body"]] = torch.tensor([0.0, 0.12, 0.04])
    return s


def test_each_termination_is_triggered_by_its_condition_only(make_football_env):
    env = make_football_env(num_envs=1)
    env.reset()
    task = env.task
    base = env.termination_parts(_constructed(env))
    assert not any(bool(v) for v in base.values()), base

    def only(name, s):
        parts = env.termination_parts(s)
        assert [k for k, v in parts.items() if bool(v)] == [name]
        assert bool(env._terminated(s))

    only("fall", _constructed(env, base_quat=quat_axis_angle([1, 0, 0], math.radians(50))))
    only("fall", _constructed(env, base_pos=torch.tensor([[0.0, 0.0, 0.45]])))
    s = _constructed(env)
    s.contact_count["ball_robot"] = torch.tensor([2.0])  # touching the ball, not with the right foot
    only("illegal_ball_contact", s)
    s = _constructed(env)
    s.contact_count["ball_robot"] = s.contact_count["ball_kick_foot"] = torch.tensor([3.0])  # the right foot: legal
    assert not env._terminated(s)
    s = _constructed(env)
    s.contact_count["robot_floor"] = torch.tensor([9.0])  # a contact with the floor that no foot accounts for
    only("illegal_ground_contact", s)
    s = _constructed(env)
    s.qpos[0, task.ball_qpos_adr] += 0.51
    only("ball_displacement", s)
    s = _constructed(env)
    s.qpos[0, task.ball_qpos_adr] += 0.45  # within 0.5 m
    assert not env._terminated(s)
    s = _constructed(env)
    s.contact_force["ball_kick_foot"] = torch.tensor([251.0])
    only("ball_force", s)
    s = _constructed(env)
    s.body_pos[0, task.extras["support_foot_body"], 0] += 0.16
    only("support_foot_motion", s)


def test_contact_time_accounting_against_a_scripted_contact(make_football_env):
    env = make_football_env(num_envs=3)
    env.reset()
    task, dt = env.task, env.dt
    on = {0: range(21, 81), 1: range(21, 61), 2: range(0)}  # 60 steps = 1.2 s, 40 steps = 0.8 s, never
    m = env.model
    for step in range(1, 101):
        s = make_state(n=3, nbody=m.nbody, nq=m.nq, nv=m.nv, extras=task.extras, task_state=task.state)
        c = torch.tensor([float(step in on[i]) for i in range(3)])
        s.contact_count = {"ball_kick_foot": c, "ball_robot": c}
        s.step = torch.full((3,), step)
        task.post_physics(s)
    ep = task.episode_metrics(torch.arange(3))
    assert torch.allclose(ep["contact_time"], torch.tensor([1.2, 0.8, 0.0]), atol=1e-5)
    assert ep["success"].tolist() == [1.0, 0.0, 0.0]  # > 1 s of contact
    assert ep["first_contact_s"][:2].tolist() == pytest.approx([21 * dt, 21 * dt])
    assert math.isnan(ep["first_contact_s"][2])
    task.reset(torch.tensor([0]))  # a new episode starts from zero
    assert task.state.contact_time[0] == 0 and math.isnan(task.state.first_contact_s[0])


def test_object_state_and_foot_above_ball_by_hand(make_football_env):
    env = make_football_env(num_envs=1)
    env.reset()
    m, ex = env.model, env.task.extras
    s = make_state(n=1, nbody=m.nbody, nq=m.nq, nv=m.nv, extras=ex)
    s.body_pos[0, ex["torso_body"]] = torch.tensor([0.0, 0.0, 0.8])
    s.body_quat[0, ex["torso_body"]] = quat_axis_angle([0, 0, 1], math.pi / 2)[0]  # torso yawed +90 deg
    a, v = env.task.ball_qpos_adr, env.task.ball_qvel_adr
    s.qpos[0, a : a + 7] = torch.tensor([1.0, 0.0, 0.11, 1, 0, 0, 0])
    s.qvel[0, v : v + 3] = torch.tensor([0.5, 0.0, 0.0])
    expected = torch.tensor([[0.0, -1.0, -0.69, 0.0, -0.5, 0.0]])  # world +x is the torso's -y
    assert torch.allclose(fb.obs_object_state(s), expected, atol=1e-6)
    # the right sole centre at (0.34, -0.1); the ball 0.1 m away horizontally -> exp(-1)
    s.body_pos[0, ex["kick_foot_body"]] = torch.tensor([0.3, -0.1, 0.3])
    s.qpos[0, a : a + 3] = torch.tensor([0.40, -0.02, 0.11])
    assert fb.rew_foot_above_ball(s, std=0.1).item() == pytest.approx(math.exp(-1.0), rel=1e-4)
    # the linear kernel (a lever: `task.rewards.foot_above_ball.kernel=linear`): 1 - tanh(0.1 / 0.1)
    assert fb.rew_foot_above_ball(s, std=0.1, kernel="linear").item() == pytest.approx(1.0 - math.tanh(1.0), rel=1e-4)
    assert fb.rew_foot_above_ball(s, std=0.2, kernel="linear").item() == pytest.approx(1.0 - math.tanh(0.5), rel=1e-4)
    # target_height: the 3-D distance to the ball's top (0.11 above its centre): the sole is at z 0.3 - 0.034,
    # the top at 0.22, so d = sqrt(0.06^2 + 0.08^2 + 0.046^2) = 0.11007
    d = math.sqrt(0.06**2 + 0.08**2 + 0.046**2)
    assert fb.rew_foot_above_ball(s, std=0.1, target_height=0.11).item() == pytest.approx(math.exp(-d * d / 0.01),
                                                                                        rel=1e-4)
    assert fb.rew_foot_above_ball(s, std=0.3, kernel="linear", target_height=0.11).item() == pytest.approx(
        1.0 - math.tanh(d / 0.3), rel=1e-4)

    # foot_lift_near_ball: the sole 0.266 m up (clipped to the 0.22 of `height`: 1) times exp(-0.1^2 / 0.1^2); at
    # half the height it pays half
    assert fb.rew_foot_lift_near_ball(s, std=0.1, height=0.22).item() == pytest.approx(math.exp(-1.0), rel=1e-4)
    s.body_pos[0, ex["kick_foot_body"], 2] = 0.034 + 0.11
    assert fb.rew_foot_lift_near_ball(s, std=0.1, height=0.22).item() == pytest.approx(0.5 * math.exp(-1.0), rel=1e-4)
    s.body_pos[0, ex["kick_foot_body"], 2] = 0.0  # the sole below the floor (never in practice): clipped to 0
    assert fb.rew_foot_lift_near_ball(s, std=0.1, height=0.22).item() == 0.0


def test_contact_reward_from_above_only_pays_a_touch_over_the_ball_centre(make_football_env):
    """`foot_ball_contact.min_sole_height`: a touch pays only while the sole centre is that high over the ball
    centre; no touch pays nothing however high the sole; without it every touch pays."""
    from types import SimpleNamespace

    env = make_football_env(num_envs=1)
    env.reset()
    m, ex = env.model, env.task.extras
    a = env.task.ball_qpos_adr
    s = make_state(n=3, nbody=m.nbody, nq=m.nq, nv=m.nv, extras=ex,
                   task_state=SimpleNamespace(foot_ball_contact=torch.tensor([True, True, False])))
    s.qpos[:, a : a + 3] = torch.tensor([0.40, -0.12, 0.11])  # the ball on the floor
    # the sole centre (ankle link + 0.034 m down, the link level) on the ball's top, at its side near the floor,
    # and high above a ball it does not touch: 0.11, -0.08 and 0.30 m over the ball centre
    s.body_pos[:, ex["kick_foot_body"]] = torch.tensor([[0.36, -0.12, 0.254], [0.26, -0.12, 0.064],
                                                        [0.36, -0.12, 0.444]])
    sole_over = fb.kick_foot_point(s)[:, 2] - 0.11
    assert sole_over.tolist() == pytest.approx([0.11, -0.08, 0.30], abs=1e-5)
    assert fb.rew_foot_ball_contact(s).tolist() == [1.0, 1.0, 0.0]
    assert fb.rew_foot_ball_contact(s, min_sole_height=0.05).tolist() == [1.0, 0.0, 0.0]
    assert fb.rew_foot_ball_contact(s, min_sole_height=0.12).tolist() == [0.0, 0.0, 0.0]  # 0.11 < 0.12
    assert fb.rew_foot_ball_contact(s, min_sole_height=-0.1).tolist() == [1.0, 1.0, 0.0]  # any touch over -0.1


def test_estimator_target_is_the_ball_in_the_torso_frame(make_football_env):
    env = make_football_env(num_envs=3)
    td = env.reset()
    s = env.state()
    t = env.task.extras["torso_body"]
    world = fb.ball_pos_w(s)
    back = s.body_pos[:, t] + mu.quat_rotate(s.body_quat[:, t], td["estimator_target"])
    assert torch.allclose(back, world, atol=1e-5)
    assert env.estimator_error_groups == {"ball_pos_cm": (slice(0, 3), 100.0)}


def test_football_metrics_from_episodes():
    from blinddex.evaluate import task_metrics

    ep = {
        "return": torch.tensor([1.0, 2.0, 3.0, 4.0]), "length": torch.full((4,), 300.0),
        "survived": torch.tensor([1.0, 1.0, 0.0, 1.0]), "success": torch.tensor([1.0, 0.0, 0.0, 1.0]),
        "contact_time": torch.tensor([1.5, 0.4, 0.0, 2.1]),
        "first_contact_s": torch.tensor([0.5, 1.0, float("nan"), 1.5]),
        "est_err/ball_pos_cm": torch.tensor([4.0, 8.0, 12.0, 8.0]), "estimator_err": torch.ones(4),
    }
    m = task_metrics("football", ep)
    assert m["success_pct"] == 50.0 and m["loc_err_cm"] == 8.0 and m["termination_pct"] == 25.0
    assert m["contact_pct"] == 75.0 and m["first_contact_s"] == pytest.approx(1.0)
    assert m["contact_time_s"] == pytest.approx(1.0)


def test_time_since_first_contact_by_hand():
    from blinddex.evaluate import time_since_first_contact

    episode = torch.tensor([0, 0, 0, 1, 1, 2, 2, 2])
    t = torch.tensor([0.0, 0.02, 0.04, 0.0, 0.02, 0.0, 0.02, 0.04])
    contact = torch.tensor([False, True, False, False, False, False, False, True])
    since = time_since_first_contact(episode, t, contact, 3)
    assert torch.allclose(since[[0, 1, 2]], torch.tensor([-0.02, 0.0, 0.02]))
    assert since[[3, 4]].isnan().all()  # never touched
    assert torch.allclose(since[[5, 6, 7]], torch.tensor([-0.04, -0.02, 0.0]))


def test_foot_ball_approach_is_the_kernels_change_and_telescopes_over_an_episode(make_football_env):
    from tensordict import TensorDict

    env = make_football_env(num_envs=2)
    env.reset()
    st, std = env.task.state, 0.3
    k = lambda d: torch.exp(-(d * d) / (std * std))  # noqa: E731
    s0 = env.state()
    d0 = (fb.kick_foot_point(s0)[:, :2] - fb.ball_pos_w(s0)[:, :2]).norm(dim=-1)
    # at reset both distances are the start's: the first step's shaping starts from there, not from 0
    assert torch.allclose(st.foot_ball_dist, d0, atol=1e-6) and torch.equal(st.foot_ball_dist, st.foot_ball_dist_prev)
    total = torch.zeros(2)
    torch.manual_seed(0)
    for _ in range(20):
        env.step(TensorDict({"action": 0.5 * torch.randn(2, 29)}, batch_size=[2]))
        s = env.state()
        d = (fb.kick_foot_point(s)[:, :2] - fb.ball_pos_w(s)[:, :2]).norm(dim=-1)
        assert torch.allclose(st.foot_ball_dist, d, atol=1e-6)
        r = fb.rew_foot_ball_approach(s, std=std)
        assert torch.allclose(r, (k(st.foot_ball_dist) - k(st.foot_ball_dist_prev)) / s.dt, atol=1e-5)
        total += r * s.dt
        if bool(s.extras["terminated"].any()) or env.step_count.min() == 0:
            pytest.skip("an episode ended during the rollout")  # the seeded rollout does not; a guard
    # potential-based: the sum over the steps is k(d_T) - k(d_0), whatever the path
    assert torch.allclose(total, k(st.foot_ball_dist) - k(d0), atol=1e-4)
    # a failing step takes the whole potential back: the terminal state's potential is 0
    s.extras["terminated"] = torch.tensor([True, False])
    r = fb.rew_foot_ball_approach(s, std=std)
    assert r[0].item() == pytest.approx(-k(st.foot_ball_dist_prev[0]).item() / s.dt, rel=1e-5)
    assert r[1].item() == pytest.approx(((k(st.foot_ball_dist) - k(st.foot_ball_dist_prev)) / s.dt)[1].item(),
                                        rel=1e-5, abs=1e-6)
