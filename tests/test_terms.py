"""Walking observation / reward / termination terms on constructed states, against hand arithmetic."""

from __future__ import annotations

import math

import pytest
import torch

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.tasks import locomotion as loco
from states import make_state, quat_axis_angle, walking_state


def test_rotations_and_projected_gravity():
    q = quat_axis_angle([1, 0, 0], math.pi / 2)  # roll +90 deg: body y axis points up
    assert torch.allclose(mu.projected_gravity(q), torch.tensor([[0.0, -1.0, 0.0]]), atol=1e-6)
    q = quat_axis_angle([0, 1, 0], 0.3)
    v = torch.tensor([[0.2, -1.0, 0.5]])
    assert torch.allclose(mu.quat_rotate(q, mu.quat_rotate_inverse(q, v)), v, atol=1e-6)
    yaw = quat_axis_angle([0, 0, 1], 0.7)
    assert mu.yaw_of_quat(yaw).item() == pytest.approx(0.7, abs=1e-6)
    # heading frame: a robot yawed by +90 deg moving along world +y moves "forward"
    q90 = quat_axis_angle([0, 0, 1], math.pi / 2)
    assert torch.allclose(mu.heading_frame_velocity(q90, torch.tensor([[0.0, 1.0, 0.0]])),
                          torch.tensor([[1.0, 0.0, 0.0]]), atol=1e-6)


def test_velocity_tracking_rewards():
    q90 = quat_axis_angle([0, 0, 1], math.pi / 2)
    s = make_state(base_quat=q90, base_lin_vel_w=torch.tensor([[0.0, 0.6, 0.1]]),
                   base_ang_vel_b=torch.tensor([[0.0, 0.0, 0.3]]),
                   task_state=walking_state(1, command=torch.tensor([[1.0, 0.0, 0.5]])))
    # heading-frame velocity (0.6, 0): error^2 = 0.4^2
    assert loco.rew_track_lin_vel_xy(s, std=0.5).item() == pytest.approx(math.exp(-0.16 / 0.25), rel=1e-5)
    assert loco.rew_track_ang_vel_z(s, std=0.5).item() == pytest.approx(math.exp(-0.04 / 0.25), rel=1e-5)
    assert mdp.rew_lin_vel_z(s).item() == pytest.approx(0.01, rel=1e-5)
    assert loco.LocomotionTask.step_metrics(None, s)["lin_vel_err"].item() == pytest.approx(0.4, rel=1e-5)


def test_penalty_terms():
    s = make_state(base_ang_vel_b=torch.tensor([[0.1, -0.2, 3.0]]))
    assert mdp.rew_ang_vel_xy(s).item() == pytest.approx(0.05, rel=1e-5)
    s.action[0, :2] = torch.tensor([1.0, 2.0])
    s.prev_action[0, :2] = torch.tensor([0.5, 2.0])
    assert mdp.rew_action_rate(s).item() == pytest.approx(0.25)
    s.qd[0, 3], s.qd_prev[0, 3] = 1.0, 0.0
    assert mdp.rew_joint_acc(s).item() == pytest.approx((1.0 / 0.02) ** 2, rel=1e-5)
    s.torque[0, :3] = torch.tensor([1.0, 2.0, -2.0])
    assert mdp.rew_joint_torques(s).item() == pytest.approx(9.0)
    tilt = make_state(base_quat=quat_axis_angle([0, 1, 0], 0.5))
    assert mdp.rew_flat_orientation(tilt).item() == pytest.approx(math.sin(0.5) ** 2, rel=1e-5)
    s.q[0, :2] = torch.tensor([1.2, -0.1])
    s.extras.update(soft_lower=torch.full((29,), -1.0), soft_upper=torch.full((29,), 1.0))
    assert mdp.rew_joint_pos_limits(s).item() == pytest.approx(0.2, rel=1e-5)


def test_feet_air_time_counts_at_touchdown_only_when_moving():
    s = make_state(n=2, task_state=walking_state(2, command=torch.tensor([[0.5, 0, 0], [0.0, 0, 0]]),
                                                 air_time_at_touchdown=torch.tensor([[0.6, 0.0], [0.6, 0.0]]),
                                                 touchdown=torch.tensor([[1.0, 0.0], [1.0, 0.0]])))
    out = loco.rew_feet_air_time(s, threshold=0.4)
    assert out.tolist() == pytest.approx([0.2, 0.0])  # standing command: no air-time reward


def test_termination_reward_reads_this_steps_terminations():
    s = make_state(n=3, extras={"terminated": torch.tensor([False, True, False])})
    assert mdp.rew_termination(s).tolist() == [0.0, 1.0, 0.0]


def test_fall_terminations(make_walking_env):
    env = make_walking_env(num_envs=3, noise=False)
    env.reset()
    bodies = env.task_cfg["terminations"]["body_floor_contact"]["bodies"]
    upright = make_state(n=3)
    upright.contact_force = {b: torch.zeros(3) for b in bodies}
    assert not env._terminated(upright).any()
    tilted = make_state(n=3, base_quat=quat_axis_angle([1, 0, 0], math.radians(75)).repeat(3, 1))
    tilted.contact_force = upright.contact_force
    assert env._terminated(tilted).all()
    assert env.termination_parts(tilted)["fall"].all()  # 75 deg > 70 deg
    low = make_state(n=3)
    low.base_pos[1, 2] = 0.2
    low.contact_force = {b: torch.zeros(3) for b in bodies}
    low.contact_force["torso_link"][2] = 50.0
    parts = env.termination_parts(low)
    assert parts["fall"].tolist() == [False, True, False] and parts["body_floor_contact"].tolist() == [False, False, True]
    assert env._terminated(low).tolist() == [False, True, True]
