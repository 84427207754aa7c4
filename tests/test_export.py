"""Deployment export (issue 19): ONNX policy and estimator with the normalizers folded in, deploy.yaml, the
onnxruntime round trip on recorded observations, and a clear error for a run without a checkpoint."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml
from conftest import assert_clean_error, call, run

ort = pytest.importorskip("onnxruntime")

RUNS = {  # one smoke run per kind of policy input: walking +IMU, -IMU, +SE; football's four variants
    ("locomotion", "imu_pe"): (), ("locomotion", "noimu_nope"): (), ("locomotion", "noimu_pe"): ("variant.se_feedback=true",),
    ("football", "privileged"): (), ("football", "blind_nose"): (), ("football", "blind_se"): (),
    ("football", "distilled"): (), ("suitcase", "blind_vs_se"): (),
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory, smoke_runs):
    """The shared smoke runs of RUNS, copied (export writes into the run) and exported."""
    root = tmp_path_factory.mktemp("export_runs")
    for (task, variant), overrides in RUNS.items():
        smoke_runs.copy(smoke_runs(task, variant, *overrides), root / task / variant / "seed0")
    from blinddex.export import export_run

    out = {}
    for i, (task, variant) in enumerate(RUNS):
        run_dir = root / task / variant / "seed0"
        if i == 0:  # the command line once; the others in this process (the same function, no start-up)
            proc = run("blinddex.export", f"run={run_dir}", cwd=root)
            assert proc.returncode == 0, proc.stderr[-3000:]
        else:
            export_run(run_dir)
        out[(task, variant)] = run_dir
    return out


def _recorded_observations(run_dir, steps=25, n=4):
    """Observations the torch policy saw in an evaluation rollout (deterministic actions), with its actions and
    estimates."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.evaluate import load_policy
    from blinddex.runs import read_run_config

    cfg = read_run_config(run_dir)
    env = make_env(cfg, num_envs=n, seed=7, nthread=1)
    policy, estimator = load_policy(cfg, Checkpoint.load(run_dir / "checkpoint.pt"), env)
    obs, actions, estimates = [], [], []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(steps):
            td = policy(td)
            obs.append(td["policy"].clone())
            actions.append(td["action"].clone())
            estimates.append(estimator.estimate(td["policy"]))
            td = env.step(td)["next"]
    env.close()
    return torch.cat(obs), torch.cat(actions), torch.cat(estimates)


@pytest.mark.parametrize("key", list(RUNS), ids=lambda k: f"{k[0]}-{k[1]}")
def test_onnx_policy_and_estimator_reproduce_torch_on_recorded_observations(exported, key):
    run_dir = exported[key]
    obs, actions, estimates = _recorded_observations(run_dir)
    policy = ort.InferenceSession(str(run_dir / "export" / "policy.onnx"))
    got = policy.run(["actions"], {"obs": obs.numpy()})[0]
    assert got.shape == tuple(actions.shape)
    # 1e-5 max abs; fp32 GEMMs of two libraries differ by a few ulps, so outputs above 1 get 1e-5 relative (the
    # smoke-trained DAgger student's outputs reach ~65: 2e-5 abs there)
    assert np.abs(got - actions.numpy()).max() <= 1e-5 * max(1.0, float(actions.abs().max()))
    est = ort.InferenceSession(str(run_dir / "export" / "estimator.onnx"))
    got_est = est.run(["estimate"], {"obs": obs.numpy()})[0]
    assert np.abs(got_est - estimates.numpy()).max() <= 1e-5 * max(1.0, float(estimates.abs().max()))
    # the files carry the deploy metadata too
    meta = json.loads({p.key: p.value for p in __import__("onnx").load(str(run_dir / "export" / "policy.onnx")).metadata_props}["blinddex_deploy"])
    assert meta == yaml.safe_load((run_dir / "export" / "deploy.yaml").read_text())


def test_deploy_yaml_describes_the_observation_exactly(exported):
    from blinddex.runs import read_run_config

    for (task, variant), run_dir in exported.items():
        meta = yaml.safe_load((run_dir / "export" / "deploy.yaml").read_text())["contract"]
        cfg = read_run_config(run_dir)
        obs = meta["observation"]
        assert [f["term"] for f in obs["frame"]] == list(cfg["variant"]["policy_terms"])
        assert sum(f["size"] for f in obs["frame"]) == obs["frame_dim"]
        se = meta["se_feedback"]
        assert obs["dim"] == obs["history"] * obs["frame_dim"] + (se["size"] if se else 0)
        assert obs["history"] == cfg["variant"]["history"]
        r = meta["robot"]
        assert len(r["joint_names"]) == len(r["kp"]) == len(r["default_pose"]) == 29
        assert r["action_scale"] == 0.25 and r["control_dt"] == pytest.approx(0.02) and r["decimation"] == 4
        vs = bool(cfg["variant"].get("variable_stiffness"))
        assert meta["policy"]["action_dim"] == (58 if vs else 29) and meta["control"]["variable_stiffness"] == vs
        for f in obs["frame"]:
            assert f["definition"], f
        if cfg["variant"].get("se_feedback"):
            assert se["start"] == obs["history"] * obs["frame_dim"] and len(se["initial"]) == se["size"]
            assert se["size"] == meta["estimator"]["dim"]
        else:
            assert se is None


def test_export_without_a_checkpoint_is_one_clear_error(tmp_path, exported):
    run_dir = exported[("football", "blind_nose")]
    empty = tmp_path / "copy"
    empty.mkdir()
    (empty / "config.yaml").write_text((run_dir / "config.yaml").read_text())
    proc = call("blinddex.export", f"run={empty}", cwd=tmp_path)
    assert_clean_error(proc, "no checkpoint to export")
    assert sorted(p.name for p in empty.iterdir()) == ["config.yaml"]  # nothing written
    assert_clean_error(call("blinddex.export", f"run={tmp_path / 'nope'}", cwd=tmp_path), "no such run directory")
    assert_clean_error(call("blinddex.export", "runs=x", cwd=tmp_path), "unknown key 'runs'")


def test_the_exported_module_is_the_training_computation_on_a_hand_sized_net():
    from blinddex.algos.normalizer import EmpiricalNormalization
    from blinddex.algos.ppo import mlp
    from blinddex.export import NormalizedMLP

    torch.manual_seed(0)
    norm = EmpiricalNormalization(3, eps=0.01)
    norm.update(torch.randn(100, 3) * torch.tensor([1.0, 5.0, 0.2]) + torch.tensor([0.5, -2.0, 3.0]))
    out_norm = EmpiricalNormalization(2, eps=1e-4)
    out_norm.update(torch.randn(100, 2) * 3.0 + 1.0)
    net = mlp(3, 2, [8])
    x = torch.randn(16, 3) * 4
    with torch.no_grad():
        expected = net(norm(x)) * (out_norm.std + out_norm.eps) + out_norm.mean
        assert torch.equal(NormalizedMLP(norm, net, out_norm)(x), expected)
        assert torch.equal(NormalizedMLP(norm, net)(x), net(norm(x)))
        # by hand for one input: (x - mean) / (std + eps) into the net
        z = (x[:1] - norm.mean) / (norm.var.sqrt() + 0.01)
        assert torch.equal(NormalizedMLP(norm, net)(x[:1]), net(z))


def _quiet_cfg(run_dir):
    """The run's config without observation noise, robot randomization or pushes (a deterministic bench)."""
    from blinddex.runs import read_run_config

    cfg = read_run_config(run_dir)
    cfg["task"]["noise"] = {}
    cfg["task"]["domain_randomization"] = {}
    if "push" in (cfg["task"].get("events") or {}):
        cfg["task"]["events"]["push"] = None
    return cfg


@pytest.mark.parametrize("key", [("locomotion", "imu_pe"), ("locomotion", "noimu_pe"), ("football", "blind_se"),
                                 ("suitcase", "blind_vs_se")],
                         ids=lambda k: f"{k[0]}-{k[1]}")
def test_play_builds_the_training_observations_from_deploy_yaml_alone(exported, key):
    """On a quiet bench, the plain-MuJoCo controller (deploy.yaml + ONNX) takes the actions the training env and
    the torch policy take, step after step: the observation, history, +SE and control metadata are complete."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.evaluate import load_policy
    from blinddex.play import _onnx_callables, play_episode

    run_dir = exported[key]
    cfg = _quiet_cfg(run_dir)
    meta = yaml.safe_load((run_dir / "export" / "deploy.yaml").read_text())
    policy, estimator = _onnx_callables(run_dir / "export", meta)
    referee = make_env(cfg, num_envs=1, seed=3, nthread=1, visual=True)
    played = play_episode(referee, meta, policy, estimator)
    referee.close()
    env = make_env(cfg, num_envs=1, seed=3, nthread=1, visual=True)
    torch_policy, _ = load_policy(cfg, Checkpoint.load(run_dir / "checkpoint.pt"), env)
    trained = []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(min(len(played), 40)):
            td = torch_policy(td)
            trained.append(td["action"][0].double().numpy())
            td = env.step(td)["next"]
            if bool(td["done"].any()):
                break
    env.close()
    n = min(len(trained), len(played), 40)
    assert n >= 10
    diff = max(float(np.abs(played[i] - trained[i]).max()) for i in range(n))
    assert diff < 1e-3 * max(1.0, float(np.abs(np.stack(trained[:n])).max())), diff


def test_play_reports_the_task_metrics_and_refuses_privileged_inputs(exported, tmp_path):
    from blinddex.play import play_run

    res = play_run(exported[("football", "blind_nose")], onnx=True, episodes=3, seed=5)
    assert res["episodes"] == 3 and res["source"] == "onnx"
    assert {"success_pct", "mean_episode_length", "termination_pct"} <= set(res["metrics"])
    proc = call("blinddex.play", f"run={exported[('football', 'privileged')]}", "episodes=1", cwd=tmp_path)
    assert_clean_error(proc, "which a robot cannot measure")
    proc = call("blinddex.play", f"run={exported[('locomotion', 'imu_pe')]}", "episodes=2", cwd=tmp_path)
    assert proc.returncode == 0 and "played 2 episodes (onnx, plain MuJoCo)" in proc.stdout, proc.stderr[-2000:]
    assert "survival_pct" in proc.stdout
