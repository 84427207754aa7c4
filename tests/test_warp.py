"""The MuJoCo Warp backend (`env.backend=warp`, Warp's CPU device) against the C backend (`mujoco.batch`).

Both environments are built from one config and one seed, so they draw the same resets, randomization, noise
and pushes; only the physics differs: float32 Warp kernels against float64 C.

Tolerances, per environment row and control step (4 physics steps) started from the same state (measured over
50 steps x 4 rows of each scene with these seeds; each bound leaves 4-40x room):

- typical (at least 95 % of the row-steps): positions 1e-5 (measured 95th percentile 7e-7: float32 rounding of
  ~1 m values over 4 steps), velocities 1e-3 (5e-5: the 10-iteration Newton solve converges to float32
  precision), actuator forces 5e-3 N (1e-4), contact-sensor forces 2e-3 of the largest reading (5e-5), rewards
  1e-5 (2.5e-7);
- every row-step: positions 1e-2, velocities 1.0, actuator forces 10 N, contact forces 5e-2 of the largest,
  rewards 1e-4 (measured maxima 1e-3, 0.23, 1.0, 2.5e-3, 1e-5). The outliers are discrete events: a joint limit
  or a contact that activates one substep earlier in float32 than in float64 (1-3 row-steps in 200).
- terminations: identical.

A free rollout (no re-synchronisation) agrees to the typical bounds for ~20-25 control steps, then drifts
(those discrete events amplify, as between any two integrators): the parity test therefore starts every step
from the C backend's state, as the issue asks ("from the same states and the same actions").
"""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
import torch

pytest.importorskip("mujoco_warp", reason="MuJoCo Warp is not installed (pip install -e '.[warp]')")
pytestmark = pytest.mark.warp  # the Warp tier (`pytest -m warp`, .ci/run after the default suite)

from conftest import compose_train, run  # noqa: E402
from blinddex.envs import make_env  # noqa: E402
from blinddex.errors import ConfigError  # noqa: E402

SCENES = {"locomotion": "imu_pe", "football": "blind_nose"}
N = 4


def _pair(task: str, **warp):
    cfg = compose_train(f"task={task}", f"variant={SCENES[task]}")
    cfg["env"]["warp"].update(warp)
    return (make_env(cfg, num_envs=N, seed=3, nthread=1, backend="batch"),
            make_env(cfg, num_envs=N, seed=3, nthread=1, backend="warp"))


@pytest.fixture(scope="module", params=list(SCENES))
def pair(request):
    envs = _pair(request.param)
    yield request.param, envs
    for e in envs:
        e.close()


def _close(a: torch.Tensor, b: torch.Tensor, atol: float, what: str) -> None:
    err = (a - b).abs().max().item()
    assert err <= atol, f"{what}: max |batch - warp| = {err:.3g} > {atol:g}"


# quantity: (typical bound, bound for every row-step); the contact force is relative to the largest reading
TOLERANCES = {"qpos": (1e-5, 1e-2), "qvel": (1e-3, 1.0), "body_pos": (1e-5, 1e-2), "actuator_force": (5e-3, 10.0),
              "contact_force": (2e-3, 5e-2), "reward": (1e-5, 1e-4)}


def test_warp_matches_batch_step_by_step(pair):
    """50 control steps with random actions, pushes, noise and randomization on, each started on both backends
    from the C backend's state: joint and base state, body positions, actuator forces, contact sensors and
    rewards agree within TOLERANCES; terminations are identical."""
    task, (eb, ew) = pair
    tb, tw = eb.reset(), ew.reset()
    g = torch.Generator().manual_seed(0)
    contacts = [a for name, (a, _) in eb.robot.sensor_adr.items() if name.startswith("contact_")]
    forces = torch.tensor([a + k for a in contacts for k in (1, 2, 3)])
    errors = {k: [] for k in TOLERANCES}  # (N,) per step: each row's largest error
    for step in range(50):
        a = 0.5 * torch.randn(N, eb.action_dim, generator=g)
        nb = eb.step_and_maybe_reset(tb.set("action", a))
        nw = ew.step_and_maybe_reset(tw.set("action", a))
        (ob, tb), (ow, tw) = nb, nw
        nb, nw = ob["next"], ow["next"]
        assert torch.equal(nb["terminated"], nw["terminated"]) and torch.equal(nb["done"], nw["done"]), step
        errors["qpos"].append((eb._qpos - ew._qpos).abs().amax(1))
        errors["qvel"].append((eb._qvel - ew._qvel).abs().amax(1))
        errors["body_pos"].append((eb._xpos - ew._xpos).abs().flatten(1).amax(1))
        errors["actuator_force"].append((eb._actuator_force - ew._actuator_force).abs().amax(1))
        fb = eb._sensordata[:, forces]
        errors["contact_force"].append((fb - ew._sensordata[:, forces]).abs().amax(1) / fb.abs().max())
        errors["reward"].append((nb["reward"] - nw["reward"]).abs()[:, 0])
        # the next step starts both from the same state (the C backend's)
        ew._qpos.copy_(eb._qpos)
        ew._qvel.copy_(eb._qvel)
        ew.refresh(forward=False)
    for k, (typical, bound) in TOLERANCES.items():
        e = torch.stack(errors[k]).flatten()
        assert (e > typical).float().mean().item() <= 0.05, f"{task} {k}: {(e > typical).sum()} of {len(e)} " \
            f"row-steps above {typical:g} (95th percentile {e.quantile(0.95).item():.3g})"
        assert e.max().item() <= bound, f"{task} {k}: max error {e.max().item():.3g} > {bound:g}"
    assert ew.sim_errors == eb.sim_errors == 0


def test_warp_partial_reset_and_randomization(pair):
    """Resetting rows 1 and 3 draws the same start states and the same per-env masses, frictions, gains and
    object properties on both backends; rows 0 and 2 keep their state and their sensor readings."""
    task, (eb, ew) = pair
    tb, tw = eb.reset(), ew.reset()
    a = torch.zeros(N, eb.action_dim)
    for _ in range(3):
        tb = eb.step_and_maybe_reset(tb.set("action", a))[1]
        tw = ew.step_and_maybe_reset(tw.set("action", a))[1]
    ew._qpos.copy_(eb._qpos)
    ew._qvel.copy_(eb._qvel)
    ew.refresh()
    kept_sensors = ew._sensordata[[0, 2]].clone()
    kept_qpos = ew._qpos[[0, 2]].clone()
    d = ew.sim.d
    kept_device = {f: ew.sim.wp.to_torch(getattr(d, f))[[0, 2]].clone() for f in ("qpos", "qvel", "qacc_warmstart")}
    mask = torch.tensor([False, True, False, True])[:, None]
    tb = eb.reset(tb.set("_reset", mask))
    tw = ew.reset(tw.set("_reset", mask))
    _close(eb._qpos, ew._qpos, 1e-6, f"{task} qpos after the partial reset")
    assert torch.equal(ew._qpos[[0, 2]], kept_qpos)
    assert torch.equal(ew._sensordata[[0, 2]], kept_sensors), "a partial reset must not recompute other rows"
    for f, v in kept_device.items():  # the device state of the other worlds is untouched too (warm start included)
        assert torch.equal(ew.sim.wp.to_torch(getattr(d, f))[[0, 2]], v), f
    _close(eb._xpos[[1, 3]], ew._xpos[[1, 3]], 1e-5, f"{task} body positions of the reset rows")
    assert set(eb._expanded) == set(ew._expanded) and eb._expanded
    for field, vb in eb._expanded.items():
        vw = ew._expanded[field]
        assert vb.shape == vw.shape, field
        _close(vb, vw, 1e-6 * max(1.0, vb.abs().max().item()), f"{task} {field}")
        # the randomized values reached the device: warp's model arrays hold them
        dev = ew.sim.wp.to_torch(getattr(ew.sim.m, field)).double().cpu()
        _close(vb, dev.reshape(vb.shape), 1e-5 * max(1.0, vb.abs().max().item()), f"{task} {field} on the device")
    # derived constants follow the randomized masses per world (set_const), as MuJoCo's mj_setConst computes them
    if "body_mass" in ew._expanded:
        model = eb.sim.get_model(3)
        dev = ew.sim.wp.to_torch(ew.sim.m.body_subtreemass)[3].double().cpu().numpy()
        np.testing.assert_allclose(dev, model.body_subtreemass, rtol=1e-5)
        for f in ("body_invweight0", "dof_invweight0", "actuator_acc0"):  # the constraint and actuator scales
            dev = ew.sim.wp.to_torch(getattr(ew.sim.m, f))[3].double().cpu().numpy()
            np.testing.assert_allclose(dev.reshape(getattr(model, f).shape), getattr(model, f), rtol=1e-4,
                                       err_msg=f)
        # one world's model as a MjModel (renders, play): its own randomized masses
        np.testing.assert_allclose(ew.sim.get_model(3).body_mass, model.body_mass, rtol=1e-6)
    ob = eb.step_and_maybe_reset(tb.set("action", a))[0]["next"]
    ow = ew.step_and_maybe_reset(tw.set("action", a))[0]["next"]
    _close(eb._qpos, ew._qpos, 2e-5, f"{task} qpos one step after the partial reset")
    _close(ob["reward"], ow["reward"], 1e-4, f"{task} reward one step after the partial reset")


def test_warp_constraint_overflow_fails_only_that_world():
    """njmax 48 constraint rows hold a standing G1 (< 30) but not one lying on the floor (~90): only the lying
    world overflows, fails, is reset to a fresh start and counted (MuJoCo's full-buffer warning); the standing
    world steps on, and nothing non-finite reaches the outputs."""
    cfg = compose_train("task=locomotion", "variant=imu_pe")
    cfg["env"]["warp"].update(njmax=48)
    env = make_env(cfg, num_envs=2, seed=0, nthread=1, backend="warp")
    td = env.reset()
    env.root.set_pose(torch.tensor([1]), pos=torch.tensor([[0.0, 0.0, 0.12]]),
                      quat=torch.tensor([[0.7071, 0.0, 0.7071, 0.0]]))
    env.refresh()
    td = env.step_and_maybe_reset(td.set("action", torch.zeros(2, 29)))[0]["next"]
    assert td["terminated"][:, 0].tolist() == [False, True] and env.sim_errors == 1
    for key in ("policy", "critic", "reward"):
        assert torch.isfinite(td[key]).all(), key
    stats = env.pop_episode_stats()
    assert stats["sim_failures"] == 1 and stats["diverged"].tolist() == [1.0]
    assert env.root.qpos()[1, 2] > 0.5  # reset to standing
    env.close()


def test_warp_contact_pool_overflow_fails_every_world(caplog):
    """The contact pool (nconmax x N) is shared: MuJoCo Warp flags every world when it overflows, so every
    world fails, with one error line naming the setting to raise."""
    cfg = compose_train("task=locomotion", "variant=imu_pe")
    cfg["env"]["warp"].update(nconmax=1)
    env = make_env(cfg, num_envs=2, seed=0, nthread=1, backend="warp")
    td = env.reset()
    with caplog.at_level("ERROR", logger="blinddex.envs.backends"):
        td = env.step_and_maybe_reset(td.set("action", torch.zeros(2, 29)))[0]["next"]
    assert td["terminated"].all() and env.sim_errors == 2
    assert any("raise env.warp.nconmax" in r.getMessage() for r in caplog.records)
    env.close()


def test_warp_refuses_a_feature_it_lacks_by_name():
    """A model MuJoCo Warp cannot simulate (here the PGS solver) is refused at start-up, naming the feature."""
    from blinddex.envs.backends import make_backend

    model = mujoco.MjModel.from_xml_string(
        "<mujoco><option solver='PGS'/><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(ConfigError, match="PGS"):
        make_backend("warp", model, 2)
    with pytest.raises(ConfigError, match="valid: batch, warp"):
        make_backend("gpu", model, 2)


def test_train_and_evaluate_football_on_warp(tmp_path):
    """The issue's smoke run: `python -m blinddex.train task=football env.backend=warp scale=smoke` (here the
    privileged variant, 4 envs, 4 evaluation episodes) trains, checkpoints and evaluates on MuJoCo Warp, and
    says so in train.log."""
    proc = run("blinddex.train", "task=football", "variant=privileged", "env.backend=warp", "scale=smoke",
               "env.num_envs=4", "eval.episodes=4", "logger=none", f"runs_root={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp_path / "football" / "privileged" / "seed0"
    assert "physics on MuJoCo Warp on cpu (float32)" in (run_dir / "train.log").read_text()
    result = json.loads((run_dir / "eval.json").read_text())
    assert result["episodes"] == 4 and result["metrics"]["diverged_pct"] == 0.0
    assert result["metrics"]["mean_episode_length"] > 0 and (run_dir / "checkpoint.pt").is_file()
