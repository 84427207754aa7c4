"""The object tasks' pose prior (`task.rewards.joint_pose`) and the training-only fade of any reward term
(`task.rewards.<name>.fade_iterations`)."""

from __future__ import annotations

import math

import pytest
import torch
from conftest import compose_train

from blinddex.errors import ConfigError

RAISED = "{right_hip_pitch_joint: -1.07, right_knee_joint: 0.5, right_ankle_pitch_joint: 0.57}"


def _env(task: str, *overrides: str, num_envs: int = 4):
    from blinddex.envs import make_env

    cfg = compose_train(f"task={task}", "variant=privileged", *overrides)
    cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
    return make_env(cfg, num_envs=num_envs, seed=0, nthread=1)


def _step(env, action: torch.Tensor):
    td = env.reset()
    td.set("action", action)
    return env.step(td)["next"]


@pytest.mark.parametrize("task", ["football", "suitcase", "skateboard"])
def test_pose_prior_is_the_gaussian_of_the_named_joints_offsets(task):
    """The term by hand: exp(-sum_j (q_rel_j - offset_j)^2 / std^2) over the named joints, from the state the env
    rewards; off (null) in every task's yaml."""
    from blinddex.envs import mdp

    assert compose_train(f"task={task}")["task"]["rewards"]["joint_pose"] is None
    env = _env(task, f"task.rewards.joint_pose={{weight: 2.0, std: 0.7, pose: {RAISED}}}")
    try:
        _step(env, torch.zeros(4, env.action_spec.shape[-1]))
        s = env._state
        names = list(env.robot.joint_names)
        idx = [names.index(j) for j in ("right_hip_pitch_joint", "right_knee_joint", "right_ankle_pitch_joint")]
        q = s.q_rel[:, idx].double()
        hand = torch.exp(-(((q - torch.tensor([-1.07, 0.5, 0.57], dtype=torch.float64)) ** 2).sum(-1)) / 0.49)
        got = mdp.rew_joint_pose(s, std=0.7, pose={"right_hip_pitch_joint": -1.07, "right_knee_joint": 0.5,
                                                   "right_ankle_pitch_joint": 0.57})
        assert torch.allclose(got.double(), hand, atol=1e-6)
        # standing near the default pose: the distance is ~ |offsets| = 1.32 rad, the reward ~ exp(-1.74 / 0.49)
        assert float(got.mean()) == pytest.approx(math.exp(-(1.07**2 + 0.5**2 + 0.57**2) / 0.49), rel=0.5)
        # the env pays weight x term x dt (no fade: the same in and out of training)
        _, parts = env._reward(s)
        assert torch.allclose(parts["joint_pose"].double(), 2.0 * got.double() * env.dt, atol=1e-7)
    finally:
        env.close()


def test_pose_prior_at_its_pose_pays_one():
    from types import SimpleNamespace

    from blinddex.envs import mdp

    q = torch.zeros(2, 3)
    q[0] = torch.tensor([0.0, 0.3, -0.2])
    s = SimpleNamespace(q_rel=q, extras={"joint_names": ("a", "b", "c")})  # the fields the term reads
    got = mdp.rew_joint_pose(s, std=0.5, pose={"b": 0.3, "c": -0.2})
    assert float(got[0]) == pytest.approx(1.0) and float(got[1]) == pytest.approx(math.exp(-0.13 / 0.25))


def test_a_faded_reward_pays_full_then_falls_linearly_and_nothing_outside_training():
    """`fade_iterations: [10, 19]`: weight x 1 before 10, x (1 - (i - 9) / 10) inside (x 0.5 at 14), x 0 from 19
    on and outside training; logged as curriculum/reward/<name>."""
    env = _env("football", f"task.rewards.joint_pose={{weight: 3.0, std: 1.0, pose: {RAISED}, "
                           "fade_iterations: [10, 19]}")
    try:
        _step(env, torch.zeros(4, env.action_spec.shape[-1]))
        s = env._state
        from blinddex.envs import mdp
        term = mdp.rew_joint_pose(s, std=1.0, pose={"right_hip_pitch_joint": -1.07, "right_knee_joint": 0.5,
                                                    "right_ankle_pitch_joint": 0.57})
        for iteration, scale in ((1, 1.0), (9, 1.0), (14, 0.5), (19, 0.0), (400, 0.0), (None, 0.0)):
            env.set_training_iteration(iteration)
            _, parts = env._reward(s)
            assert torch.allclose(parts["joint_pose"], 3.0 * scale * term * env.dt, atol=1e-7), iteration
            assert env.curriculum()["curriculum/reward/joint_pose"] == pytest.approx(scale)
        # another term is untouched by the fade
        alive = next(w for name, _, w, _ in env._rewards if name == "alive")
        assert float(parts["alive"][0]) == pytest.approx(alive * env.dt)
    finally:
        env.close()


@pytest.mark.parametrize("entry, message", [
    ("{weight: 1.0, std: 1.0, pose: {right_knee: 0.5}}", "names no joint 'right_knee'; joints: left_hip_pitch_joint"),
    ("{weight: 1.0, std: 0.0, pose: {right_knee_joint: 0.5}}", "joint_pose.std must be a number > 0"),
    ("{weight: 1.0, std: 1.0, pose: {}}", "joint_pose.pose must map joint names"),
    ("{weight: 1.0, std: 1.0, pose: 0.5}", "joint_pose.pose must map joint names"),
    ("{weight: 1.0, std: 1.0, pose: {right_knee_joint: 0.5}, fade_iterations: [20, 10]}",
     r"task.rewards.joint_pose.fade_iterations must be \[start, full\]"),
    ("{weight: 1.0, std: 1.0}", "joint_pose.pose must map joint names"),
])
def test_pose_prior_rejects_a_bad_entry(entry, message):
    with pytest.raises(ConfigError, match=message):
        _env("football", f"task.rewards.joint_pose={entry}", num_envs=2)


def test_a_bad_fade_is_refused_when_the_config_is_validated():
    """Before any run directory: the config check reads fade_iterations on every reward term."""
    from blinddex.config.schema import validated

    with pytest.raises(ConfigError, match=r"task.rewards.alive.fade_iterations must be \[start, full\]"):
        validated(compose_train("task=football", "variant=privileged", "+task.rewards.alive.fade_iterations=[5]"))


@pytest.mark.parametrize("task", ["football", "suitcase", "skateboard"])
def test_a_run_config_from_before_the_pose_prior_still_builds_its_env(tmp_path, task):
    """A config.yaml written before `rewards.joint_pose` existed (no entry) is read with the entry null, as it
    trained, so its run still evaluates, plays and teaches; a config that has the entry keeps its value."""
    import yaml

    from blinddex.envs import make_env
    from blinddex.runs import read_run_config

    cfg = compose_train(f"task={task}", "variant=privileged")
    del cfg["task"]["rewards"]["joint_pose"]
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(cfg))
    read = read_run_config(tmp_path)
    assert "joint_pose" in read["task"]["rewards"] and read["task"]["rewards"]["joint_pose"] is None
    make_env(read, num_envs=1, seed=0, nthread=1).close()
    cfg["task"]["rewards"]["joint_pose"] = {"weight": 1.0, "std": 1.0, "pose": {"right_knee_joint": 0.5}}
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(cfg))
    assert read_run_config(tmp_path)["task"]["rewards"]["joint_pose"]["pose"] == {"right_knee_joint": 0.5}


@pytest.mark.parametrize("entry, message", [
    ("{weight: 1.0, pose: {right_knee_joint: 0.5}}", "joint_pose.std must be a number > 0"),
    ("{weight: 1.0, std: x, pose: {right_knee_joint: 0.5}}", "joint_pose.std must be a number > 0"),
    ("{weight: 1.0, std: 1.0, pose: {right_knee_joint: q}}", "joint_pose.pose.right_knee_joint must be an offset"),
])
def test_pose_prior_rejects_a_bad_value_in_one_line(entry, message):
    with pytest.raises(ConfigError, match=message):
        _env("football", f"task.rewards.joint_pose={entry}", num_envs=2)


def test_a_fade_before_any_training_iteration_pays_nothing_and_the_plus_form_is_hinted():
    """A built env is outside training until told an iteration: a faded term pays 0; `fade_iterations` on a
    yaml entry that lacks it is hinted with Hydra's '+'."""
    from blinddex.config.overrides import compose_config

    env = _env("football", f"task.rewards.joint_pose={{weight: 3.0, std: 1.0, pose: {RAISED}, "
                           "fade_iterations: [10, 19]}")
    try:
        _step(env, torch.zeros(4, env.action_spec.shape[-1]))
        _, parts = env._reward(env._state)
        assert bool((parts["joint_pose"] == 0.0).all())
        assert env.curriculum()["curriculum/reward/joint_pose"] == 0.0
    finally:
        env.close()
    with pytest.raises(ConfigError, match=r"add it with \+task.rewards.alive.fade_iterations=<value>"):
        compose_config("train", ["task=football", "variant=privileged", "task.rewards.alive.fade_iterations=[5,10]"])
