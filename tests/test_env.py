"""The batched G1 environment: specs, partial resets, the contact signal, determinism, groups, failures."""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
import pytest
import torch
from conftest import WALKING_VARIANTS
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs


@pytest.mark.parametrize("variant", WALKING_VARIANTS)
def test_check_env_specs(make_walking_env, variant):
    env = make_walking_env(variant, num_envs=2)
    check_env_specs(env)


def test_model_matches_paper_control(make_walking_env):
    env = make_walking_env()
    m = env.model
    assert m.nu == 29 and env.robot.nu == 29
    assert m.opt.timestep == pytest.approx(0.005)
    assert env.decimation == 4 and env.dt == pytest.approx(0.02)  # 50 Hz policy
    assert m.nmesh == 0  # training models carry no visual meshes
    assert np.all(m.actuator_ctrllimited == 0)  # a is not clipped
    # knees-bent keyframe and the actuators in joint order
    assert env.q_default[env.robot.joint_names.index("left_knee_joint")] == pytest.approx(0.669)
    for i, name in enumerate(env.robot.joint_names):
        assert m.actuator_trnid[i, 0] == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
    assert m.dof_armature[env.robot.qvel_adr].min() > 0


def test_action_mapping(make_walking_env):
    env = make_walking_env(num_envs=3)
    env.reset()
    a = torch.randn(3, 29) * 3.0  # large actions: not clipped
    env.step(TensorDict({"action": a}, batch_size=[3]))
    expected = env.q_default + 0.25 * a
    assert torch.allclose(env._ctrl.float(), expected, atol=1e-6)


def test_partial_reset_changes_only_reset_rows(make_walking_env):
    env = make_walking_env(num_envs=4)
    td = env.reset()
    gen = torch.Generator().manual_seed(1)
    for _ in range(5):
        td = env.step(td.set("action", 0.3 * torch.randn(4, 29, generator=gen)))["next"]
    qpos_before = env.state().qpos.clone()
    policy_before = td["policy"].clone()
    mask = torch.tensor([False, True, False, True])[:, None]
    out = env._reset(TensorDict({"_reset": mask}, batch_size=[4]))  # what the Collector's auto-reset calls
    keep = ~mask[:, 0]
    assert torch.equal(env.state().qpos[keep], qpos_before[keep])
    assert torch.equal(out["policy"][keep], policy_before[keep])
    assert not torch.equal(env.state().qpos[~keep], qpos_before[~keep])
    assert torch.all(env.step_count[~keep] == 0) and torch.all(env.step_count[keep] == 5)


@pytest.mark.parametrize("variant", ["imu_pe", "noimu_pe"])
def test_contact_signal_matches_pd(make_walking_env, variant):
    """e_t = 0.25 a_{t-1} - q_rel_t read from `policy` gives the actuator torque kp e - kd qdot."""
    env = make_walking_env(variant, num_envs=3, noise=False, dr=False)
    td = env.reset()
    gen = torch.Generator().manual_seed(2)
    for _ in range(3):
        td = env.step(td.set("action", 0.5 * torch.randn(3, 29, generator=gen)))["next"]
    obs, lay = td["policy"], env.policy_layout
    e = 0.25 * obs[:, lay["last_action"]] - obs[:, lay["q_rel"]]
    qd = obs[:, lay["qd"]]
    env.sim.forward()  # actuator forces at the current state
    kp, kd = torch.as_tensor(env.robot.kp).float(), torch.as_tensor(env.robot.kd).float()
    effort = torch.as_tensor(env.robot.effort).float()
    expected = (kp * e - kd * qd).clamp(-effort, effort)
    assert torch.allclose(env._actuator_force.float(), expected, atol=1e-3, rtol=1e-4)


def _rollout(env, steps: int, seed: int):
    gen = torch.Generator().manual_seed(seed)
    td = env.reset()
    rows = []
    for _ in range(steps):
        td = td.set("action", 0.5 * torch.randn(env.num_envs, 29, generator=gen))
        td, td_next = env.step_and_maybe_reset(td)
        rows.append(td["next"].select("policy", "critic", "reward", "done").clone())
        td = td_next
    return torch.stack(rows)


def test_determinism_same_seed(make_walking_env):
    a = _rollout(make_walking_env(num_envs=3, seed=7), 120, seed=0)
    b = _rollout(make_walking_env(num_envs=3, seed=7), 120, seed=0)
    c = _rollout(make_walking_env(num_envs=3, seed=8), 120, seed=0)
    assert (a == b).all()
    assert not torch.equal(a["critic"], c["critic"])  # the env seed matters (initial state, DR, noise)
    assert a["done"].any()  # 120 steps (2 s episodes) cross auto-resets


def test_observation_groups(make_walking_env):
    env = make_walking_env("imu_pe", num_envs=2, noise=False)
    td = env.reset()
    s = env.state()
    pol, crit, est = td["policy"], td["critic"], td["estimator_target"]
    # without noise the critic starts with exactly the actor's terms
    assert torch.equal(crit[:, : pol.shape[-1]], pol)
    lay = env.critic_layout
    assert torch.allclose(crit[:, lay["base_lin_vel"]], s.base_lin_vel_b)
    assert torch.allclose(est, torch.cat([s.projected_gravity, s.base_ang_vel_b, s.base_lin_vel_b], -1))
    blind = make_walking_env("noimu_nope", num_envs=2)
    assert set(blind.policy_layout) == {"command", "q_rel", "qd"}
    assert {"projected_gravity", "ang_vel"} <= set(blind.critic_layout)


def test_noise_only_on_policy(make_walking_env):
    env = make_walking_env("imu_pe", num_envs=2, noise=True)
    td = env.reset()
    pol, crit = td["policy"], td["critic"]
    diff = (pol - crit[:, : pol.shape[-1]]).abs()
    lay = env.policy_layout
    assert diff[:, lay["qd"]].max() <= 1.5 + 1e-5 and diff[:, lay["qd"]].max() > 0.1
    assert diff[:, lay["command"]].max() == 0.0  # no noise on the command


def test_domain_randomization_ranges(make_walking_env):
    env = make_walking_env(num_envs=16)
    mass = env.dr.body_mass[:, 1:] / env.dr.nominal_mass[1:]
    assert mass.min() >= 0.9 - 1e-9 and mass.max() <= 1.1 + 1e-9 and mass.std() > 0.01
    # a link scaled in mass keeps its shape: each principal inertia scales by the same factor (issue 16)
    inertia = env.dr.body_inertia[:, 1:] / env.dr.nominal_inertia[1:]
    assert torch.allclose(inertia, mass[..., None].expand_as(inertia), rtol=1e-12)
    got = env.sim.get_model(3)  # and the simulation itself uses them
    assert got.body_inertia[5] == pytest.approx((env.dr.nominal_inertia[5] * mass[3, 4]).numpy(), rel=1e-12)
    fr = env.dr.geom_friction[:, :, 0]
    assert fr.min() >= 0.4 and fr.max() <= 1.2
    assert torch.all(fr == fr[:, :1])  # one coefficient per environment
    assert fr[:, 0].std() > 0.05
    kp = env.dr.gain[:, :, 0] / env.dr.nominal_gain
    assert kp.min() >= 0.9 - 1e-9 and kp.max() <= 1.1 + 1e-9 and kp.std() > 0.01
    assert torch.allclose(-env.dr.bias[:, :, 1], env.dr.gain[:, :, 0])  # position servo stays consistent


def test_push_changes_base_velocity(make_walking_env):
    env = make_walking_env(num_envs=64, noise=False, push=True)
    env.reset()
    push = next(e for e in env._events if e.name == "push")
    push.remaining[:] = 1  # every env is due at the next tick
    before = env.root.qvel()[:, :2]
    push.tick(env)
    kick = env.root.qvel()[:, :2] - before
    assert kick.abs().max() <= 0.5 + 1e-9 and kick.abs().mean() > 0.1
    assert torch.all((push.remaining >= 50) & (push.remaining <= 150))  # re-armed: 1-3 s at 50 Hz


def test_simulation_error_resets_and_counts(make_walking_env, monkeypatch):
    env = make_walking_env(num_envs=3)
    td = env.reset()
    real_step = env.sim.batch.step

    def failing_step(ids=None, nstep=1, stage=0):
        real_step(ids, nstep=nstep, stage=stage)
        raise mujoco.batch.SimulationError(np.array([1]), "mjWARN_BADQACC (test)")

    monkeypatch.setattr(env.sim.batch, "step", failing_step)
    td, td_next = env.step_and_maybe_reset(td.set("action", torch.zeros(3, 29)))
    # a failed simulation terminates (no bootstrapping from its state), earns nothing, and is reset
    assert td["next", "terminated"][:, 0].tolist() == [False, True, False]
    assert not td["next", "truncated"].any()
    assert td["next", "reward"][1, 0] == 0.0
    assert env.sim_errors == 1
    assert env.step_count.tolist() == [1, 0, 1]  # row 1 was reset
    stats = env.pop_episode_stats()
    assert stats["sim_failures"] == 1 and stats["sim_failed_envs"] == 1
    assert stats["diverged"].tolist() == [1.0] and stats["survived"].tolist() == [0.0]
    assert stats["ended_by/diverged"].tolist() == [1.0] and stats["ended_by/fall"].tolist() == [0.0]


def test_diverging_physics_is_caught_per_env(make_walking_env):
    """A huge velocity makes MuJoCo warn (and silently reset that sim to qpos0): the env must notice it, reset
    the row to a fresh start and report it; the other rows are untouched and nothing non-finite comes out."""
    env = make_walking_env(num_envs=4, noise=False, push=False)
    td = env.reset()
    env.root.set_velocity(torch.tensor([2]), lin=torch.tensor([[1e12, 0.0, 0.0]]))
    td, _ = env.step_and_maybe_reset(td.set("action", torch.zeros(4, 29)))
    nxt = td["next"]
    assert nxt["terminated"][:, 0].tolist() == [False, False, True, False]
    for key in ("policy", "critic", "reward"):
        assert torch.isfinite(nxt[key]).all(), key
    assert int(env.sim._warning[:, :, 1].sum()) == 0  # counted once, then cleared
    stats = env.pop_episode_stats()
    assert stats["sim_failures"] == 1 and stats["diverged"].tolist() == [1.0]
    base = env.root.qpos()
    assert torch.isfinite(base).all() and (base[:, 2] > 0.5).all()  # every robot standing at a fresh start


def test_staggered_episode_ends_spread_the_time_outs_and_leave_the_cut_episodes_out(make_walking_env):
    # what a resumed run does: each env's first episode times out after 1..T steps, drawn per env; the cut
    # episodes are not reported, the full ones after them are, and tasks still see the true step count
    env = make_walking_env(num_envs=32, noise=False, push=False, episode_s=0.4)  # T = 20 steps, all stand
    T = env.max_episode_steps
    assert T == 20
    env.stagger_episode_ends()
    td = env.reset()
    first_end = torch.full((32,), -1)
    reported = []
    for t in range(1, 2 * T + 1):
        td, td_next = env.step_and_maybe_reset(td.set("action", torch.zeros(32, 29)))
        assert not td["next", "terminated"].any()  # nobody falls in 0.4 s: every end is a time-out
        ended = td["next", "truncated"][:, 0] & (first_end < 0)
        first_end[ended] = t
        stats = env.pop_episode_stats()
        reported += stats.get("length", torch.zeros(0)).tolist()
        td = td_next
    assert (first_end >= 1).all() and (first_end <= T).all()
    assert len(set(first_end.tolist())) >= 8  # spread over the episode length, not all at step T
    # every reported episode is a full one: the second episode of each env (those that started by step T)
    assert reported and set(reported) == {float(T)}
    assert len(reported) == 32
    # a fresh env (and every evaluation) does not stagger: all 32 time out together at step T
    env2 = make_walking_env(num_envs=32, noise=False, push=False, episode_s=0.4)
    td = env2.reset()
    for t in range(1, T + 1):
        td, td_next = env2.step_and_maybe_reset(td.set("action", torch.zeros(32, 29)))
        assert bool(td["next", "truncated"].all()) == (t == T)
        td = td_next
    assert env2.pop_episode_stats()["length"].tolist() == [float(T)] * 32


def test_cut_and_full_episodes_ending_in_the_same_step_keep_their_own_values():
    from blinddex.envs.episodes import EpisodeStats

    stats = EpisodeStats(4, ("lin_vel_err",), ("alive",))
    stats.cut[[0, 2]] = True
    zeros, ones = torch.zeros(4), torch.ones(4)
    done = torch.tensor([True, True, True, False])
    terminated = torch.tensor([False, True, False, False])
    stats.update(ones * torch.tensor([1.0, 2.0, 3.0, 4.0]), {"alive": ones}, {"lin_vel_err": ones * 0.5},
                 terminated, done, zeros.bool(), at_end={"success": torch.tensor([10.0, 20.0, 30.0])})
    out = stats.pop()
    # only row 1 (full, fell) is reported, with its own return and at-end value; the cut flags are spent
    assert out["return"].tolist() == [2.0] and out["survived"].tolist() == [0.0]
    assert out["success"].tolist() == [20.0] and out["length"].tolist() == [1.0]
    assert not stats.cut.any()


def test_fall_terminates(make_walking_env):
    env = make_walking_env(num_envs=2, noise=False, push=False, episode_s=10.0)
    td = env.reset()
    ever = torch.zeros(2, dtype=torch.bool)
    for _ in range(150):  # zero actions: a fixed PD target cannot balance the G1, it tips over
        td = env.step(td.set("action", torch.zeros(2, 29)))["next"]
        assert not td["truncated"].any()
        ever |= td["terminated"][:, 0]
    assert ever.all()


def test_rendering_model_keeps_meshes_and_layout():
    from conftest import compose_train

    from blinddex.robot import build_g1_spec, compile_robot

    cfg = compose_train()["robot"]
    train_model, _ = compile_robot(build_g1_spec(cfg, visual=False), cfg)
    vis_model, _ = compile_robot(build_g1_spec(cfg, visual=True), cfg)
    assert train_model.nmesh == 0 and vis_model.nmesh > 30
    assert (vis_model.nq, vis_model.nv, vis_model.nu) == (train_model.nq, train_model.nv, train_model.nu) == (36, 35, 29)
    assert vis_model.body_mass.sum() == pytest.approx(train_model.body_mass.sum())
    assert train_model.body_mass.sum() == pytest.approx(33.34, abs=0.05)
    # the rendered floor carries a checker (to show translation) and nothing else of it differs
    floor = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor") for m in (train_model, vis_model)]
    assert train_model.geom_matid[floor[0]] == -1 and vis_model.ntex == train_model.ntex + 1
    assert vis_model.mat_texid[vis_model.geom_matid[floor[1]], mujoco.mjtTextureRole.mjTEXROLE_RGB] >= 0
    for field in ("geom_friction", "geom_size", "geom_contype", "geom_conaffinity", "geom_solref", "geom_solimp"):
        assert (getattr(train_model, field)[floor[0]] == getattr(vis_model, field)[floor[1]]).all(), field


def _task_variant_grid():
    from blinddex.config import group_options
    from blinddex.envs.registry import all_tasks

    return [(t, v) for t, cls in sorted(all_tasks().items()) for v in cls.variants if v in group_options("variant")]


@pytest.mark.parametrize("task,variant", _task_variant_grid())
def test_blind_policy_input_ignores_privileged_state(task, variant):
    """For every registered task x variant: changing privileged state (joint states kept) leaves `policy`
    bit-identical, while the critic sees the change. Football's blind variants: the ball's pose and velocity."""
    from conftest import compose_train

    from blinddex.envs import make_env

    cfg = compose_train(f"task={task}", f"variant={variant}")
    cfg["task"]["noise"] = {}
    env = make_env(cfg, num_envs=3, seed=0, nthread=1)
    edits = env.task.privileged_edits(cfg["variant"])
    assert edits or variant == "privileged", f"{task}/{variant} declares no privileged state"
    env.reset()
    for name, edit in edits.items():
        env.refresh()
        before_pol, before_crit = env.newest_frame("policy"), env.newest_frame("critic")
        edit(env)
        env.refresh()  # derived quantities (body poses, contact sensors) follow the edited state
        assert torch.equal(before_pol, env.newest_frame("policy")), name
        assert not torch.equal(before_crit, env.newest_frame("critic")), name
    env.close()


def test_imu_variant_sees_orientation(make_walking_env):
    """The edit the -IMU variants must not see does reach the +IMU actor (the leakage test can fail)."""
    env = make_walking_env("imu_pe", num_envs=2, noise=False)
    env.reset()
    env.refresh()
    before = env.newest_frame("policy")
    from blinddex.envs.tasks.locomotion import edit_base_orientation_and_ang_vel

    edit_base_orientation_and_ang_vel(env)
    env.refresh()
    assert not torch.equal(before, env.newest_frame("policy"))


def _se_env(make_walking_env, n=3):
    from conftest import compose_train

    from blinddex.envs import make_env

    cfg = compose_train("variant.se_feedback=true")
    return make_env(cfg, num_envs=n, seed=0, nthread=1)


def test_se_feedback_appends_previous_estimate_and_resets_to_initial(make_walking_env):
    env = _se_env(make_walking_env)
    sl = env.policy_layout["se_estimate"]
    assert sl.stop == env.observation_spec["policy"].shape[-1] and sl.stop - sl.start == 9
    env.se_initial = torch.arange(9, dtype=torch.float32)
    td = env.reset()
    assert torch.equal(td["policy"][:, sl], env.se_initial.expand(3, -1))
    estimate = torch.randn(3, 9)
    out = env.step(td.set("action", torch.zeros(3, 29)).set("estimate", estimate))["next"]
    assert torch.equal(out["policy"][:, sl], estimate)
    out = env._reset(TensorDict({"_reset": torch.tensor([[False], [True], [False]])}, batch_size=[3]))
    assert torch.equal(out["policy"][1, sl], env.se_initial)
    assert torch.equal(out["policy"][0, sl], estimate[0])
    with pytest.raises(KeyError, match="estimate"):
        env.step(out.set("action", torch.zeros(3, 29)).exclude("estimate"))


def test_se_policy_input_holds_the_estimators_previous_output_under_the_collector(make_walking_env):
    from tensordict.nn import TensorDictSequential
    from conftest import TINY
    from torchrl.collectors import Collector

    from blinddex.algos.estimator import EstimatorLearner
    from blinddex.algos.ppo import make_networks

    env = _se_env(make_walking_env, n=4)
    d = env.observation_spec["policy"].shape[-1]
    nets = make_networks(d, env.observation_spec["critic"].shape[-1], 29, TINY)
    est = EstimatorLearner(d, 9, dict(hidden=[16], input_eps=1e-2, target_eps=1e-4), TINY)
    collector = Collector(env, TensorDictSequential(nets.actor, est.module), frames_per_batch=4 * 30,
                          total_frames=4 * 30, auto_register_policy_transforms=False)
    batch = next(iter(collector))
    collector.shutdown()
    sl = env.policy_layout["se_estimate"]
    nxt, done = batch["next", "policy"][..., sl], batch["next", "done"][..., 0]
    assert torch.equal(nxt[~done], batch["estimate"][~done])  # z_hat(t) is the input at t + 1
    # and the estimator read the policy input that carried z_hat(t - 1)
    with torch.no_grad():
        assert torch.allclose(est.estimator.estimate(batch["policy"]), batch["estimate"], atol=1e-6)
