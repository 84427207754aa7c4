"""The learning levers (issue 35), each off by default: terminations softened during training, a per-joint initial
action std, a critic warm-up, a training episode length apart from evaluation's, and the distance kernels and
reward staging of `blinddex.envs.mdp`."""

from __future__ import annotations

import copy
import json
import math

import pytest
import torch
from conftest import TINY, assert_clean_error, call, compose_train, fake_batch

from blinddex.algos.ppo import PPO, action_std_per_joint, init_action_mean, init_action_std, make_networks
from blinddex.config.schema import validated
from blinddex.envs import mdp
from blinddex.envs.soft_terminations import SoftTerminations, parse_soft_terminations
from blinddex.envs.terms import CHOICES
from blinddex.errors import ConfigError
from blinddex.runs import config_differences

FALL = {"fall": {"max_tilt_deg": 70.0, "min_base_height": 0.35}, "body_floor_contact": {"bodies": ["pelvis"],
                                                                                         "min_force": 1.0}}


# ---------------------------------------------------------------------------- every lever is off by default
def test_every_lever_is_off_at_the_paper_scale_and_older_runs_still_resume():
    cfg = compose_train("task=football", "variant=privileged", "scale=paper")
    assert cfg["curriculum"]["soft_terminations"] is None and cfg["task"]["soft_terminations"] is None
    assert cfg["task"]["train_episode_s"] is None
    assert (cfg["algo"]["init_noise_std"], cfg["algo"]["critic_warmup_iterations"]) == (1.0, 0)
    old = copy.deepcopy(cfg)  # a config.yaml written before these keys existed
    for section, key in (("curriculum", "soft_terminations"), ("task", "soft_terminations"),
                         ("task", "train_episode_s"), ("algo", "critic_warmup_iterations")):
        del old[section][key]
    assert config_differences(old, cfg) == []
    changed = compose_train("task=football", "variant=privileged", "scale=paper", "algo.critic_warmup_iterations=5",
                            "task.train_episode_s=3.0")
    assert config_differences(old, changed) == ["algo.critic_warmup_iterations", "task.train_episode_s"]


# ---------------------------------------------------------------------------- soft terminations
def test_soft_termination_entries_are_checked_against_the_tasks_terminations():
    ok = parse_soft_terminations({"fall": {"penalty": -1, "until_iteration": 3}}, FALL, "locomotion")
    assert ok["fall"].penalty == -1.0 and ok["fall"].until_iteration == 3 and ok["fall"].param is None
    bad = {
        "no termination of task 'locomotion' (its terminations: fall, body_floor_contact)": {"fal": {"penalty": -1}},
        "has no key 'weight' (valid keys: penalty, until_iteration, param, start_value, ramp_iterations)":
            {"fall": {"weight": -1}},
        "penalty and until_iteration go together": {"fall": {"penalty": -1.0}},
        "until_iteration must be an integer >= 1": {"fall": {"penalty": -1.0, "until_iteration": 0}},
        "penalty must be a number": {"fall": {"penalty": "a", "until_iteration": 2}},
        "param, start_value and ramp_iterations go together": {"fall": {"param": "max_tilt_deg"}},
        "not a numeric parameter of termination 'body_floor_contact' (its numeric parameters: min_force)":
            {"body_floor_contact": {"param": "bodies", "start_value": 1, "ramp_iterations": [0, 5]}},
        "ramp_iterations must be [start, full]":
            {"fall": {"param": "max_tilt_deg", "start_value": 80, "ramp_iterations": [5, 1]}},
        "must be a mapping": {"fall": 3},
    }
    for message, entry in bad.items():
        with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")
                           .replace("]", r"\]")):
            parse_soft_terminations(entry, FALL, "locomotion")


def test_a_ramped_threshold_moves_from_its_start_value_to_the_tasks_and_is_full_outside_training():
    soft = SoftTerminations({"fall": {"param": "max_tilt_deg", "start_value": 89.0, "ramp_iterations": [10, 20]}},
                            [(k, None, p) for k, p in FALL.items()], "locomotion")
    params = FALL["fall"]
    got = {}
    for it in (1, 9, 10, 15, 20, 500, None):
        soft.set_iteration(it)
        got[it] = soft.params("fall", params)["max_tilt_deg"]
        assert soft.params("fall", params)["min_base_height"] == 0.35 and not soft.penalized("fall")
    assert got[1] == got[9] == 89.0
    assert got[10] == pytest.approx(89.0 + (70.0 - 89.0) * 1 / 11)
    assert got[15] == pytest.approx(89.0 + (70.0 - 89.0) * 6 / 11)  # ramp_scale: (15 - 10 + 1) / 11
    assert got[20] == got[500] == got[None] == 70.0
    soft.set_iteration(None)
    assert soft.params("fall", params) is params  # evaluation: the task's own parameters, untouched
    assert soft.reward_names == ()


def test_a_softened_termination_is_a_penalty_for_its_iterations_then_ends_episodes_and_never_in_evaluation(
        make_walking_env):
    # min_base_height ramped from 2 m: a standing robot (pelvis 0.76 m) "falls" until iteration 10
    entry = {"penalty": -2.0, "until_iteration": 5, "param": "min_base_height", "start_value": 2.0,
             "ramp_iterations": [10, 20]}
    env = make_walking_env(num_envs=2, noise=False, dr=False, push=False, soft_terminations={"fall": entry})
    td = env.reset()
    env.pop_episode_stats()
    env.set_training_iteration(1)
    assert env.curriculum() == {"curriculum/soft/fall": 1.0, "curriculum/fall.min_base_height": 0.0}
    for _ in range(3):  # the condition holds, the episode goes on: -2 per step as its own reward part
        td["action"] = torch.zeros(2, 29)
        out = env.step(td)["next"]
        assert not out["terminated"].any()
        td = out
    assert env.pop_episode_stats().get("return") is None  # no episode ended
    env.set_training_iteration(6)  # the penalty phase is over, the ramp not begun: it terminates
    assert env.curriculum()["curriculum/soft/fall"] == 0.0
    td["action"] = torch.zeros(2, 29)
    out = env.step(td)["next"]
    assert out["terminated"].all()
    ep = env.pop_episode_stats()
    assert ep["reward/soft/fall"].tolist() == [-6.0, -6.0]  # 3 penalized steps x -2, not scaled by dt
    assert ep["ended_by/fall"].tolist() == [1.0, 1.0] and ep["length"].tolist() == [4.0, 4.0]
    env.set_training_iteration(None)  # evaluation: the task's terminations, in full, no penalty
    td = env.reset()
    for _ in range(3):
        td["action"] = torch.zeros(2, 29)
        out = env.step(td)["next"]
        assert not out["terminated"].any()  # the standing robot is above the task's 0.35 m
        td = out
    assert env.soft.params("fall", env._terminations[0][2]) is env._terminations[0][2]


def test_an_unknown_soft_termination_is_one_line_and_writes_nothing(tmp_path):
    run_dir = tmp_path / "run"
    proc = call("blinddex.train", "task=locomotion", "variant=imu_pe", "scale=smoke", "logger=none",
                f"run_dir={run_dir}", "curriculum.soft_terminations={falls: {penalty: -1.0, until_iteration: 3}}",
                cwd=tmp_path)
    assert_clean_error(proc, "error:", "curriculum.soft_terminations names 'falls'", "fall, body_floor_contact")
    assert proc.returncode == 2 and not run_dir.exists()


# ---------------------------------------------------------------------------- a training episode length
def test_training_episodes_time_out_at_train_episode_s_and_evaluation_at_episode_s(make_walking_env):
    env = make_walking_env(num_envs=2, noise=False, dr=False, push=False, train_episode_s=0.2)
    full = round(env.task_cfg["episode_s"] / env.dt)
    assert env.max_episode_steps == full > 10  # no iteration set: the task's episode_s (2 s at scale=smoke)
    env.reset()
    env.set_training_iteration(1)
    assert env.max_episode_steps == 10 and env._step_limit.tolist() == [10, 10]  # running episodes too
    td = env.reset()
    for step in range(1, 11):
        td["action"] = torch.zeros(2, 29)
        out = env.step(td)["next"]
        assert bool(out["truncated"].all()) == (step == 10) and not out["terminated"].any()
        td = out
    env.set_training_iteration(None)
    assert env.max_episode_steps == full
    with pytest.raises(ConfigError, match="task.train_episode_s=0.001 is not allowed"):
        make_walking_env(num_envs=1, train_episode_s=0.001)


# ---------------------------------------------------------------------------- per-joint initial action std
NAMES = ("left_hip_pitch_joint", "left_knee_joint", "left_ankle_roll_joint", "waist_yaw_joint",
         "left_shoulder_pitch_joint", "left_elbow_joint", "left_wrist_yaw_joint")


def test_per_joint_action_std_by_group_and_regex_first_match_wins():
    std = action_std_per_joint({"legs": 0.5, "waist": 0.3, "arms": 1.0}, NAMES)
    assert std.tolist() == pytest.approx([0.5, 0.5, 0.5, 0.3, 1.0, 1.0, 1.0])
    std = action_std_per_joint({".*_wrist_.*": 0.2, "arms": 0.8, ".*": 0.4}, NAMES)
    assert std.tolist() == pytest.approx([0.4, 0.4, 0.4, 0.4, 0.8, 0.8, 0.2])
    nets = make_networks(3, 4, 2 * len(NAMES), TINY)  # +VS: the gain logits take their joint's std
    init_action_std(nets, {"legs": 0.5, "waist": 0.3, "arms": 1.0}, NAMES)
    assert nets.action_std().tolist() == pytest.approx([0.5, 0.5, 0.5, 0.3, 1.0, 1.0, 1.0] * 2)
    plain = make_networks(3, 4, 2, {**TINY, "init_noise_std": 0.7})
    init_action_std(plain, 0.7, NAMES[:2])  # a number: make_networks set it
    assert plain.action_std().tolist() == pytest.approx([0.7, 0.7])


def test_per_joint_action_std_errors_name_the_groups():
    with pytest.raises(ConfigError, match=r"'hands' matches no joint; keys: groups legs, waist, arms or a regular"):
        action_std_per_joint({"legs": 0.5, "hands": 0.3, "arms": 1.0}, NAMES)
    with pytest.raises(ConfigError, match="these match no key: waist_yaw_joint"):
        action_std_per_joint({"legs": 0.5, "arms": 1.0}, NAMES)
    for bad in (0.0, -1.0, "a", True):
        with pytest.raises(ConfigError, match="an action std is a number > 0"):
            action_std_per_joint({"legs": bad, "waist": 0.3, "arms": 1.0}, NAMES)
    with pytest.raises(ConfigError, match="neither a body group nor a regular expression"):
        action_std_per_joint({"legs(": 0.5}, NAMES)
    with pytest.raises(ConfigError, match="algo.init_noise_std=abc is not allowed"):
        validated(compose_train("task=locomotion", "algo.init_noise_std=abc"))


# ---------------------------------------------------------------------------- initial mean action per joint
def test_initial_mean_action_sets_the_named_joints_bias_and_moves_the_mean_there():
    """`algo.init_action_mean`: the last layer's bias of each matched joint (first match wins) is its value; the
    other joints keep theirs; the policy's mean over random inputs then sits within the untrained layer's
    spread of that value. Off (null) by default; a key matching no joint or a value that is no number is one
    error."""
    torch.manual_seed(0)
    nets = make_networks(3, 4, len(NAMES), TINY)
    last = [m for m in nets.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
    before = last.bias.detach().clone()
    init_action_mean(nets, {"left_knee_joint": 2.0, "legs": -4.0}, NAMES)
    bias = last.bias.detach()
    assert bias[:3].tolist() == pytest.approx([-4.0, 2.0, -4.0])
    assert torch.equal(bias[3:], before[3:])
    from tensordict import TensorDict
    loc = nets.actor(TensorDict({"policy": torch.randn(256, 3)}, batch_size=[256]))["loc"].detach()
    assert loc[:, 1].mean().item() == pytest.approx(2.0, abs=0.5) and loc[:, 0].mean().item() == pytest.approx(-4.0, abs=0.5)
    assert abs(loc[:, 4].mean().item()) < 0.5
    init_action_mean(nets, None, NAMES)  # off: untouched
    assert torch.equal(last.bias.detach(), bias)
    assert compose_train("task=football", "variant=privileged")["algo"]["init_action_mean"] is None
    with pytest.raises(ConfigError, match=r"'hands' matches no joint; keys: groups legs, waist, arms"):
        init_action_mean(nets, {"hands": 1.0}, NAMES)
    for bad in ("abc", "{legs: x}", "{}"):
        with pytest.raises(ConfigError, match="algo.init_action_mean=.* is not allowed: null, or a mapping"):
            validated(compose_train("task=football", "variant=privileged", f"algo.init_action_mean={bad}"))


# ---------------------------------------------------------------------------- critic warm-up
def _state(module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def test_critic_warmup_updates_only_the_critic_for_its_iterations():
    torch.manual_seed(0)
    nets = make_networks(3, 4, 2, TINY)
    ppo = PPO(nets, {**TINY, "critic_warmup_iterations": 2})
    actor0, critic0 = _state(nets.actor), _state(nets.critic)  # the actor's includes its std and normalizer
    gen = torch.Generator().manual_seed(0)
    for it in (1, 2):
        ppo.begin_iteration(it)
        stats = ppo.update(fake_batch(nets, seed=it), generator=gen)
        assert stats["critic_warmup"] == 1.0 and stats["lr"] == TINY["lr"]  # the KL rule waits too
        assert all(torch.equal(v, actor0[k]) for k, v in nets.actor.state_dict().items())  # bit for bit
    critic = nets.critic.state_dict()
    assert not all(torch.equal(v, critic0[k]) for k, v in critic.items() if k.endswith("weight"))
    assert int(nets.critic_norm.count) == 64 and int(nets.actor_norm.count) == 0
    ppo.begin_iteration(3)  # warm-up over: the actor learns
    stats = ppo.update(fake_batch(nets, seed=3), generator=gen)
    assert stats["critic_warmup"] == 0.0
    assert not all(torch.equal(v, actor0[k]) for k, v in nets.actor.state_dict().items())
    off = PPO(make_networks(3, 4, 2, TINY), TINY)  # off by default: no extra metric
    assert "critic_warmup" not in off.update(fake_batch(off.nets, seed=1), generator=gen)


# ---------------------------------------------------------------------------- all switches in one smoke run
def test_a_smoke_run_with_every_lever_on(tmp_path):
    from blinddex.checkpoint import Checkpoint
    from blinddex.runner import Runner

    std = {"legs": 0.5, "waist": 0.3, "arms": 1.0}
    cfg = compose_train("task=locomotion", "variant=imu_pe", "seed=0", "eval.enabled=false", f"run_dir={tmp_path}/r",
                        "algo.critic_warmup_iterations=2", "algo.init_noise_std={legs: 0.5, waist: 0.3, arms: 1.0}",
                        "task.train_episode_s=0.1",
                        "curriculum.soft_terminations={fall: {penalty: -1.0, until_iteration: 1}}")
    runner = Runner(cfg)
    runner.run()
    rows = [json.loads(line) for line in (tmp_path / "r" / "metrics.jsonl").read_text().splitlines()]
    assert [r["critic_warmup"] for r in rows] == [1.0, 1.0]
    assert [r["curriculum/soft/fall"] for r in rows] == [1.0, 0.0]
    assert all(r["episodes"] >= 8 and r["episode/length"] <= 5 for r in rows)  # 0.1 s = 5 steps, not 2 s
    assert "episode/reward/soft/fall" in rows[0]
    ckpt = Checkpoint.load(tmp_path / "r" / "checkpoint.pt")
    actor = ckpt.learner_state["actor"]
    scale = next(v for k, v in actor.items() if k.endswith("state_independent_scale"))
    names = runner.env.robot.joint_names
    assert torch.equal(scale, action_std_per_joint(std, names))  # the per-joint std, untouched by the warm-up
    assert int(next(v for k, v in actor.items() if k.endswith("count"))) == 0  # nor the actor's normalizer
    assert scale[names.index("left_knee_joint")] == 0.5 and scale[names.index("right_wrist_yaw_joint")] == 1.0


# ---------------------------------------------------------------------------- distance kernels, reward staging
def test_distance_kernels_and_reward_staging_against_hand_arithmetic():
    d = torch.tensor([0.0, 0.1, 0.3])
    # 1 - tanh(d / 0.1): 1, 1 - tanh(1) = 0.2384058, 1 - tanh(3) = 0.0049452
    assert mdp.kernel_linear(d, 0.1).tolist() == pytest.approx([1.0, 0.2384058, 0.0049452], abs=1e-6)
    # exp(-d^2 / 0.2^2): 1, exp(-0.25) = 0.7788008, exp(-2.25) = 0.1053992
    assert mdp.kernel_gaussian(d, 0.2).tolist() == pytest.approx([1.0, 0.7788008, 0.1053992], abs=1e-6)
    assert torch.equal(mdp.distance_kernel(d, 0.2), mdp.kernel_gaussian(d, 0.2))
    assert torch.equal(mdp.distance_kernel(d, 0.1, kernel="linear"), mdp.kernel_linear(d, 0.1))
    # the linear kernel still pulls at 3 std, where the gaussian is flat: slope of 1 - tanh(x) is -(1 - tanh^2)
    assert mdp.kernel_linear(torch.tensor([0.3]), 0.1) > 10 * mdp.kernel_gaussian(torch.tensor([0.6]), 0.2)
    assert math.isclose(float(mdp.kernel_gaussian(torch.tensor([0.3]), 0.3)), math.exp(-1.0), rel_tol=1e-6)
    with pytest.raises(ConfigError, match="kernel='tanh' is not a distance kernel; kernels: gaussian, linear"):
        mdp.distance_kernel(d, 0.1, kernel="tanh")
    assert CHOICES["kernel"] == tuple(mdp.DISTANCE_KERNELS)  # what the config check accepts


def test_a_term_kernel_is_checked_before_a_run_starts(tmp_path):
    proc = call("blinddex.train", "task=football", "variant=privileged", "scale=smoke", "logger=none",
                "+task.rewards.foot_above_ball.kernel=tanh", f"run_dir={tmp_path / 'run'}", cwd=tmp_path)
    assert_clean_error(proc, "task.rewards.foot_above_ball.kernel='tanh' is not one of gaussian, linear")
    assert not (tmp_path / "run").exists()
    # a parameter the yaml leaves at its default, given without '+': the error says how to add it
    proc = call("blinddex.train", "task=football", "variant=privileged", "scale=smoke", "logger=none",
                "task.rewards.foot_above_ball.kernel=linear", f"run_dir={tmp_path / 'run'}", cwd=tmp_path)
    assert_clean_error(proc, "task.rewards.foot_above_ball.kernel is an optional parameter",
                       "+task.rewards.foot_above_ball.kernel=<value>")
    assert not (tmp_path / "run").exists()
    # reach x (1 + lift): nothing without the reach, the lift doubles a full reach
    reach, lift = torch.tensor([0.0, 0.5, 1.0, 1.0]), torch.tensor([1.0, 0.5, 0.0, 1.0])
    assert mdp.staged_reward(reach, lift).tolist() == pytest.approx([0.0, 0.75, 1.0, 2.0])
