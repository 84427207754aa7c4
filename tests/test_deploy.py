"""deploy.yaml as an outsider reads it (issue 34): the control contract and the simulator's model hold the values of
the compiled model and the config, and the standalone client (examples/sim2sim_client.py: mujoco, numpy,
onnxruntime and yaml, never blinddex) replays `blinddex.play onnx=true` from deploy.yaml, the ONNX files and the
public MJCF alone."""

from __future__ import annotations

import ast
import math
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from conftest import REPO, compose_train, load_script

ort = pytest.importorskip("onnxruntime")

CLIENT = REPO / "examples" / "sim2sim_client.py"
RUNS = {  # +IMU, K = 1; -IMU with +SE, +VS and a history of 3 (every path of the contract the client reads)
    "imu_pe": ("variant=imu_pe",),
    "se_vs": ("variant=noimu_pe", "variant.se_feedback=true", "variant.variable_stiffness=true", "variant.history=3"),
}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Two smoke walking runs trained in this process (1 iteration each) and exported: {name: run dir}."""
    from blinddex.export import export_run
    from blinddex.runner import Runner

    root = tmp_path_factory.mktemp("deploy_runs")
    out = {}
    for name, overrides in RUNS.items():
        cfg = compose_train("task=locomotion", *overrides, f"run_dir={root / name}", "eval.enabled=false",
                            "train.iterations=1", "env.nthread=1", "train.torch_threads=1")
        Runner(cfg).run()
        export_run(root / name)
        out[name] = root / name
    return out


def _load(run_dir: Path) -> dict:
    return yaml.safe_load((run_dir / "export" / "deploy.yaml").read_text())


def _mjcf() -> Path:
    from blinddex.robot import locate_g1_mjcf

    return locate_g1_mjcf()


def _client_module():
    return load_script(CLIENT, "sim2sim_client")


def _env(run_dir: Path, quiet: bool = False, **kw):
    from blinddex.envs import make_env
    from blinddex.runs import read_run_config

    cfg = read_run_config(run_dir)
    if quiet:  # no observation noise, randomization or pushes: a deterministic bench
        cfg["task"]["noise"], cfg["task"]["domain_randomization"] = {}, {}
        cfg["task"]["events"]["push"] = None
    return cfg, make_env(cfg, num_envs=1, seed=kw.pop("seed", 0), nthread=1, **kw)


@pytest.mark.parametrize("name", list(RUNS))
def test_deploy_yaml_holds_the_contract_and_the_model_as_compiled(exported, name):
    run_dir = exported[name]
    text = (run_dir / "export" / "deploy.yaml").read_text()
    d = yaml.safe_load(text)
    for header in ("1. the robot's control contract", "2. the simulator's model", "3. the evaluation scenario"):
        assert f"# {'-' * 64} {header}" in text
    cfg, env = _env(run_dir)
    m, r, rc, tc = env.model, env.robot, cfg["robot"], cfg["task"]
    try:
        c, sim, ev = d["contract"], d["simulator"], d["evaluation"]
        rob = c["robot"]
        # the control contract
        assert rob["joint_names"] == list(r.joint_names) and len(rob["joint_names"]) == m.nu == 29
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in rob["joint_names"]]
        assert [int(m.actuator_trnid[i, 0]) for i in range(m.nu)] == jid  # actuator order = joint order
        assert rob["kp"] == m.actuator_gainprm[:, 0].tolist() == (-m.actuator_biasprm[:, 1]).tolist()
        assert rob["kd"] == (-m.actuator_biasprm[:, 2]).tolist()
        assert rob["effort_limit"] == m.actuator_forcerange[:, 1].tolist() == (-m.actuator_forcerange[:, 0]).tolist()
        assert rob["default_pose"] == m.key_qpos[r.keyframe, m.jnt_qposadr[jid]].tolist()
        for i, joint in enumerate(rob["joint_names"]):  # ... and the values conf/robot/g1.yaml gives
            entry = next(e for e in rc["joints"] if re.fullmatch(e["match"], joint))
            assert (rob["kp"][i], rob["kd"][i], rob["effort_limit"][i]) == (entry["kp"], entry["kd"], entry["effort"])
            assert sim["joints"]["armature"][i] == entry["armature"]
        assert rob["action_scale"] == rc["action_scale"] == 0.25 and rob["decimation"] == rc["decimation"]
        assert rob["control_dt"] == rc["decimation"] * m.opt.timestep and rob["control_hz"] == pytest.approx(50.0)
        assert c["control"]["variable_stiffness"] == bool(cfg["variant"].get("variable_stiffness"))
        assert c["control"]["action_clip"] == "none"
        assert "q_des = default_pose + action_scale" in c["control"]["position_target"]
        obs = c["observation"]
        assert [f["term"] for f in obs["frame"]] == list(cfg["variant"]["policy_terms"])
        assert obs["history"] == cfg["variant"]["history"] and obs["dim"] == env.buffers["policy"].dim
        assert all(f["unit"] and f["definition"] for f in obs["frame"])
        assert obs["noise"] == {k: v for k, v in tc["noise"].items() if k in cfg["variant"]["policy_terms"]}
        for key in ("scale", "clip", "normalizer"):
            assert obs[key]
        assert c["estimator"]["dim"] == env.se_dim and c["estimator"]["fed_back"].startswith(
            "yes" if cfg["variant"]["se_feedback"] else "no")
        cmd = c["commands"]
        assert cmd["order"] == ["lin_vel_x", "lin_vel_y", "ang_vel_z"]
        assert cmd["ranges"] == {k: tc["commands"][k] for k in cmd["order"]}
        assert cmd["units"] == {"lin_vel_x": "m/s", "lin_vel_y": "m/s", "ang_vel_z": "rad/s"}
        assert "world z" in cmd["meaning"]["ang_vel_z"] and "heading" in cmd["heading_frame"]
        assert cmd["standing_prob"] == tc["commands"]["standing_prob"]
        assert cmd["redraw"]["interval_s"] == tc["events"]["resample_command"]["interval_s"]
        # the simulator's model
        o, opt = sim["option"], m.opt
        assert o["timestep"] == opt.timestep == rc["option"]["timestep"] == 0.005
        assert (o["integrator"], o["solver"], o["cone"]) == (rc["option"]["integrator"], rc["option"]["solver"],
                                                             rc["option"]["cone"]) == ("implicitfast", "newton",
                                                                                       "pyramidal")
        assert int(getattr(mujoco.mjtIntegrator, f"mjINT_{o['integrator'].upper()}")) == opt.integrator
        assert int(getattr(mujoco.mjtSolver, f"mjSOL_{o['solver'].upper()}")) == opt.solver
        assert (o["iterations"], o["ls_iterations"]) == (opt.iterations, opt.ls_iterations) == (
            rc["option"]["iterations"], rc["option"]["ls_iterations"])
        assert (o["tolerance"], o["ls_tolerance"]) == (opt.tolerance, opt.ls_tolerance)
        assert o["gravity"] == opt.gravity.tolist()
        dofs = m.jnt_dofadr[jid]
        j = sim["joints"]
        assert j["names"] == rob["joint_names"]
        assert j["armature"] == m.dof_armature[dofs].tolist() and min(j["armature"]) > 0
        assert j["damping"] == m.dof_damping[dofs].tolist() == [0.0] * 29 and j["doc"]["damping"].startswith("none")
        assert j["frictionloss"] == m.dof_frictionloss[dofs].tolist() == [0.0] * 29
        assert j["doc"]["frictionloss"].startswith("none")
        assert j["range"] == m.jnt_range[jid].tolist()
        floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        assert sim["floor"]["friction"] == m.geom_friction[floor].tolist()
        assert sim["floor"]["friction"][0] == rc["floor_friction"]
        assert sim["robot_geoms"]["friction"] == m.geom_friction[floor + 1].tolist()
        assert sim["self_collision"] is rc["self_collision"] is True
        assert sim["start"]["base_pos"][2] == rc["default_pose"]["base_height"] == m.key_qpos[r.keyframe, 2]
        assert sim["start"]["randomization"]["joint_pos_noise"] == tc["init"]["joint_pos_noise"]
        assert "implicit" in sim["actuators"]["kd_integration"] and sim["actuators"]["ctrllimited"] is False
        assert sim["scene"]["task_bodies"] == []
        # the evaluation scenario
        push = tc["events"]["push"]
        assert ev["push"]["max_vel_xy"] == push["max_vel_xy"] == 0.5
        assert ev["push"]["max_speed"] == pytest.approx(0.5 * math.sqrt(2.0), abs=1e-6)
        assert ev["push"]["interval_s"] == push["interval_s"]
        assert ev["episode_s"] == tc["episode_s"] and ev["episode_steps"] == env.max_episode_steps
        assert ev["episodes"] == cfg["eval"]["episodes"]
        assert {k: v["params"] for k, v in ev["terminations"].items()} == tc["terminations"]
        assert "survives" in ev["survival"] and ev["domain_randomization"] == tc["domain_randomization"]
    finally:
        env.close()


def test_the_client_builds_the_training_model_from_the_public_mjcf(exported):
    """The client's model (MJCF + deploy.yaml's simulator section) is play's model in everything the dynamics
    read: masses, inertias, armature, damping, limits, actuators, contacts, options."""
    client = _client_module()
    for name, run_dir in exported.items():
        built = client.build_model(_mjcf(), _load(run_dir))
        _, env = _env(run_dir, quiet=True, visual=True)
        ref = env.sim.get_model(0)
        try:
            for f in ("body_mass", "body_inertia", "body_pos", "body_quat", "body_ipos", "body_iquat", "dof_armature",
                      "dof_damping", "dof_frictionloss", "jnt_range", "jnt_actfrcrange", "jnt_actfrclimited",
                      "actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "actuator_ctrllimited",
                      "actuator_trnid", "geom_friction", "geom_contype", "geom_conaffinity", "geom_condim",
                      "geom_solref", "geom_solimp", "geom_size", "geom_type", "geom_bodyid"):
                assert np.array_equal(getattr(built, f), getattr(ref, f)), f
            for f in ("timestep", "integrator", "solver", "cone", "iterations", "ls_iterations", "tolerance",
                      "ls_tolerance", "jacobian", "impratio", "disableflags", "enableflags"):
                assert getattr(built.opt, f) == getattr(ref.opt, f), f
            assert built.nexclude == ref.nexclude and np.array_equal(built.opt.gravity, ref.opt.gravity)
        finally:
            env.close()


def _isolated(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """The client in a fresh interpreter that cannot import blinddex (python -I; the package blocked as well,
    since the venv installs it into site-packages)."""
    boot = ("import runpy, sys; sys.modules['blinddex'] = None; "
            f"sys.argv = {[str(CLIENT), *args]!r}; runpy.run_path({str(CLIENT)!r}, run_name='__main__')")
    return subprocess.run([sys.executable, "-I", "-c", boot], capture_output=True, text=True, timeout=timeout,
                          cwd=CLIENT.parent)


def test_the_client_imports_only_mujoco_numpy_onnxruntime_and_yaml():
    tree = ast.parse(CLIENT.read_text())
    roots = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    roots |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 0}
    assert roots - set(sys.stdlib_module_names) == {"mujoco", "numpy", "onnxruntime", "yaml"}


@pytest.mark.parametrize("name", list(RUNS))
def test_the_client_replays_play_onnx_from_the_same_start(exported, name, tmp_path, monkeypatch):
    """On a quiet bench (no pushes, noise or randomization) and from play's start state, the standalone client
    takes play's actions and follows its joint trajectory step for step, and ends the episode when play does."""
    from blinddex import play

    run_dir = exported[name]
    meta = _load(run_dir)
    start, traj = {}, []
    reset, step = play.Controller.reset, play._step_physics

    def recording_reset(self, data, command):
        start.update(qpos=data.qpos.copy(), qvel=data.qvel.copy(),
                     command=np.zeros(0) if command is None else np.asarray(command, dtype=np.float64))
        return reset(self, data, command)

    def recording_step(model, data, nstep, max_qvel):
        failed = step(model, data, nstep, max_qvel)
        traj.append(data.qpos.copy())
        return failed

    monkeypatch.setattr(play.Controller, "reset", recording_reset)
    monkeypatch.setattr(play, "_step_physics", recording_step)
    _, referee = _env(run_dir, quiet=True, visual=True, seed=3)
    try:
        played = np.array(play.play_episode(referee, meta, *play._onnx_callables(run_dir / "export", meta)))
        stats = referee.pop_episode_stats()
        max_steps = referee.max_episode_steps
    finally:
        referee.close()
    steps = len(played)  # the whole episode (a smoke policy stands for a while, then falls or times out)
    assert steps >= 20, steps
    ended_by = [k.removeprefix("ended_by/") for k, v in stats.items() if k.startswith("ended_by/") and v.sum() > 0]
    expected = ended_by[0] if ended_by else "time-out"
    assert steps == max_steps or ended_by, stats
    np.savez(tmp_path / "init.npz", **start)
    proc = _isolated("--export", str(run_dir / "export"), "--mjcf", str(_mjcf()), "--episodes", "1",
                     "--scenario", "quiet", "--init", str(tmp_path / "init.npz"), "--steps", str(steps),
                     "--record", str(tmp_path / "client.npz"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = np.load(tmp_path / "client.npz")
    assert len(got["actions"]) == steps and str(got["ended"]) == expected  # the client's terminations are play's
    # the same computation in the same order (MuJoCo C, onnxruntime): equal to rounding
    assert np.abs(got["actions"] - played[:steps]).max() < 1e-6
    assert np.abs(got["qpos"] - np.array(traj[:steps])).max() < 1e-9


def test_the_client_runs_the_evaluation_scenario_and_refuses_what_it_cannot_build(exported, tmp_path):
    run_dir = exported["se_vs"]
    proc = _isolated("--export", str(run_dir / "export"), "--mjcf", str(_mjcf()), "--episodes", "2", "--seed", "1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines[:2]] == ["episode 0", "episode 1"]
    assert re.fullmatch(r"survival: [0-2]/2 episodes \(\d+\.\d %\), 2\.0 s each, scenario evaluation", lines[-1])
    # a scene with objects (the object tasks) is refused in one line
    export = tmp_path / "export"
    export.mkdir()
    d = _load(run_dir)
    d["simulator"]["scene"]["task_bodies"] = ["ball"]
    (export / "deploy.yaml").write_text(yaml.safe_dump(d))
    proc = _isolated("--export", str(export), "--mjcf", str(_mjcf()))
    assert proc.returncode == 2 and proc.stderr.strip() == (
        "error: task 'locomotion' adds bodies to the scene (ball); this client builds the robot and the floor only")


def test_export_command_line(exported, tmp_path, capsys):
    from blinddex.export import main

    with pytest.raises(SystemExit) as exc:
        main(["runs=x"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: python -m blinddex.export: unknown key 'runs'") and "\n" not in err
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2 and "--run" in capsys.readouterr().err
    main([f"run={exported['imu_pe']}", f"out={tmp_path / 'out'}"])
    printed = capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["deploy.yaml", "estimator.onnx", "policy.onnx"]
    assert f"deploy: {tmp_path / 'out' / 'deploy.yaml'}" in printed


def test_the_clients_floor_contact_termination_is_plays(exported):
    """The pelvis / torso floor-contact termination (the replays above end by tilt) on lying and standing states:
    the client's contact-force sum and blinddex's contact sensors agree."""
    import torch

    client = _client_module()
    run_dir = exported["imu_pe"]
    d = _load(run_dir)
    d["evaluation"]["terminations"].pop("fall")
    model = client.build_model(_mjcf(), d)
    data = mujoco.MjData(model)
    scenario = client.Scenario(d, model, client.Controller(d, run_dir / "export", model), np.random.default_rng(0),
                               quiet=True)
    _, env = _env(run_dir, quiet=True)
    lying = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]  # 90 degrees about y: face down
    seen = []
    try:
        for z, quat in ((0.76, [1.0, 0.0, 0.0, 0.0]), (0.3, lying), (0.12, lying), (0.08, lying), (0.05, lying)):
            env.root.set_pose(pos=torch.tensor([[0.0, 0.0, z]]), quat=torch.tensor([quat]))
            env.root.set_velocity(lin=torch.zeros(1, 3), ang=torch.zeros(1, 3))
            env.set_joint_positions(torch.tensor([0]), env.q_default[None])
            env.refresh()
            theirs = bool(env.termination_parts(env.state())["body_floor_contact"][0])
            mujoco.mj_resetData(model, data)
            data.qpos[:7] = [0.0, 0.0, z, *quat]
            data.qpos[scenario.ctrl.qadr] = scenario.ctrl.default
            mujoco.mj_forward(model, data)
            ours = scenario.terminated(data) == "body_floor_contact"
            assert ours == theirs, (z, ours, theirs)
            seen.append(ours)
    finally:
        env.close()
    assert seen[0] is False and True in seen  # standing: no contact; lying low: contact
