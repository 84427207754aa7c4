"""The skateboard model (issue 17): masses, lean-to-steer, rolling along and not across, resting height."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from blinddex.envs.tasks.skateboard import BOARD_BODY, BoardCfg, add_board, steer_coefficients, steer_of_tilt


def _board(cfg: BoardCfg | None = None):
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.005
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    add_board(spec, cfg or BoardCfg(), pos=(0.0, 0.0))
    m = spec.compile()
    d = mujoco.MjData(m)
    for _ in range(100):  # settle on the wheels
        mujoco.mj_step(m, d)
    return m, d


def _q(m, d, joint: str) -> float:
    return float(d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)]])


def _yaw(q) -> float:
    return math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))


def test_masses_are_explicit_and_add_up():
    cfg = BoardCfg()
    m, _ = _board(cfg)
    body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
    assert m.body_subtreemass[body(BOARD_BODY)] == pytest.approx(2.8)  # 1.0 + 2 x 0.5 + 4 x 0.2 (DHAL's parts)
    assert 2.0 <= cfg.total_mass <= 3.5  # a real board's range
    assert m.body_mass[body(BOARD_BODY)] == pytest.approx(cfg.deck_mass)  # the deck's geoms share its mass
    for t in ("front", "rear"):
        assert m.body_mass[body(f"truck_{t}")] == pytest.approx(cfg.truck_mass)
        for side in ("left", "right"):
            assert m.body_mass[body(f"wheel_{t}_{side}")] == pytest.approx(cfg.wheel_mass)
            # a solid cylinder about its axle: I = m r^2 / 2
            inertia = m.body_inertia[body(f"wheel_{t}_{side}")]
            assert max(inertia) == pytest.approx(cfg.wheel_mass * cfg.wheel_radius**2 / 2, rel=1e-6)


def test_it_rests_level_on_four_wheels_at_the_deck_height():
    cfg = BoardCfg()
    m, d = _board(cfg)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BOARD_BODY)
    assert d.xpos[b][2] == pytest.approx(cfg.deck_height + cfg.thickness / 2, abs=2e-3)  # ~0.107 m
    assert abs(_q(m, d, "tilt_front")) < 1e-3 and np.allclose(d.xquat[b], [1, 0, 0, 0], atol=2e-3)
    wheels = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for c in d.contact[: d.ncon] for g in (c.geom1, c.geom2)}
    assert {f"wheel_{t}_{s}" for t in ("front", "rear") for s in ("left", "right")} <= wheels


def test_steer_polynomial_is_the_lean_to_steer_relation():
    for rake in (30.0, 45.0, 55.0):
        c = steer_coefficients(rake, 1.0)
        k = math.tan(math.radians(rake))
        assert c[1] == pytest.approx(k)
        for t in np.linspace(-0.1, 0.1, 21):  # the tilt range
            poly = sum(ci * t**i for i, ci in enumerate(c))
            assert poly == pytest.approx(math.atan(k * math.sin(t)), rel=3e-4, abs=1e-12)  # 5th order left out
        assert steer_coefficients(rake, -1.0) == [-x for x in c]


def test_a_leaning_deck_steers_its_trucks_into_the_lean_and_the_board_turns_that_way():
    m, d = _board()
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BOARD_BODY)
    d.xfrc_applied[b] = [0, 0, 0, 2.0, 0, 0]  # a torque about +x: the left edge rises, the deck leans right
    for _ in range(200):
        mujoco.mj_step(m, d)
    tilt_f, steer_f, steer_r = _q(m, d, "tilt_front"), _q(m, d, "steer_front"), _q(m, d, "steer_rear")
    assert tilt_f < -2e-3  # the trucks tilt left relative to the leaning deck
    assert steer_f == pytest.approx(steer_of_tilt(tilt_f, BoardCfg().rake_deg), rel=0.05)  # tan(rake) sin(tilt)
    assert steer_f < 0 < steer_r  # front truck to the right, rear to the left
    yaw0, y0 = _yaw(d.qpos[3:7]), d.qpos[1]
    d.qvel[0] = 1.0  # roll forward, still leaning right
    for _ in range(160):
        mujoco.mj_step(m, d)
    turned = _yaw(d.qpos[3:7]) - yaw0
    assert turned < -5e-3 and d.qpos[1] < y0  # it turns right (clockwise from above) and drifts right
    # the turn matches the steering geometry: yaw rate = v tan(steer) / (wheelbase / 2)
    expected = -0.8 * 0.8 * math.tan(abs(steer_f)) / (BoardCfg().wheelbase / 2)
    assert turned == pytest.approx(expected, rel=0.3)


def test_it_rolls_along_its_axis_and_barely_moves_when_pushed_across():
    m, d = _board()
    x0 = d.qpos[0]
    d.qvel[0] = 1.0
    for _ in range(200):  # 1 s
        mujoco.mj_step(m, d)
    along = d.qpos[0] - x0
    m, d = _board()
    y0 = d.qpos[1]
    d.qvel[1] = 1.0
    for _ in range(200):
        mujoco.mj_step(m, d)
    across = abs(d.qpos[1] - y0)
    assert along > 0.7  # it rolls on (spinning up the wheels and the bearings cost a little)
    assert across < 0.1  # the wheels' sliding friction stops it within a few cm
    assert along > 10 * across
