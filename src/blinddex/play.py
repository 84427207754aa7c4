"""Sim-to-sim: run an exported policy in plain MuJoCo (one `MjData` of the full visual model), its observations
built from `deploy.yaml` alone, and report the episodes' metrics as evaluate does.

    python -m blinddex.play run=runs/locomotion/imu_pe/seed0 onnx=true [episodes=20] [seed=1000] [video=<mp4>]
    python -m blinddex.play runs/locomotion/imu_pe/seed0 --episodes 20     # the same keys as flags; --help lists them

What comes from where:

- **the controller** (the thing a robot would run) uses only `<export>/deploy.yaml` and the ONNX files: the
  joint order, the default pose, the action scale, Kp / Kd / effort limits (written into the model's actuators),
  the decimation, every observation term (projected gravity from the pelvis quaternion, the pelvis angular
  velocity, joint positions relative to the default pose, joint velocities, the last action, the velocity
  command), the history K and its order, +SE (the estimator's previous output appended, starting from its
  initial value) and +VS (alpha = sigmoid of the extra outputs scaling the gains);
- **the scenario** (what a test bench provides: the initial state, pushes and command changes, object
  placement, and the referee: terminations, rewards, success) comes from the task's environment, run as a
  one-simulation bookkeeper: before each control step MuJoCo's state is copied into it and its events act
  (a push changes the pelvis velocity), after the physics the new state is copied into it and it scores the
  step. It never steps physics itself; the physics is `mj_step` on the plain `MjData`.

A variant whose actor reads a term a robot cannot measure (the privileged variants' object state) is refused.
`onnx=false` runs the checkpoint's networks (torch) through the same loop, for comparison.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Callable

import blinddex.config  # noqa: E402,F401  (first: an unknown MUJOCO_GL set aside before mujoco is imported)

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless rendering of video=
import mujoco  # noqa: E402
import numpy as np
import torch
import yaml

from blinddex import cli
from blinddex.errors import BlindDexError, ConfigError, exit_on_user_error

DEPLOYABLE = ("projected_gravity", "ang_vel", "q_rel", "qd", "last_action", "command")


class Controller:
    """The deployed policy: observations from MjData by deploy.yaml, ONNX (or torch) inference, PD targets."""

    def __init__(self, meta: dict[str, Any], model: mujoco.MjModel, policy: Callable[[np.ndarray], np.ndarray],
                 estimator: Callable[[np.ndarray], np.ndarray] | None):
        self.meta, self.policy, self.estimator = meta, policy, estimator
        c = self.contract = meta["contract"]
        r, obs = c["robot"], c["observation"]
        bad = [f["term"] for f in obs["frame"] if f["term"] not in DEPLOYABLE]
        if bad:
            raise ConfigError(f"variant {meta['variant']!r} reads {', '.join(bad)}, which a robot cannot measure: "
                              f"play runs deployable (blind) variants only")
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in r["joint_names"]]
        if min(jid) < 0:
            raise ConfigError("deploy.yaml names joints the model does not have")
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self.dadr = np.array([model.jnt_dofadr[j] for j in jid])
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE][0]
        self.base_q, self.base_v = int(model.jnt_qposadr[free]), int(model.jnt_dofadr[free])
        self.default = np.array(r["default_pose"])
        self.kp, self.kd, self.effort = (np.array(r[k]) for k in ("kp", "kd", "effort_limit"))
        self.scale, self.decimation = float(r["action_scale"]), int(r["decimation"])
        self.nu = len(self.default)
        self.vs = bool(c["control"]["variable_stiffness"])
        self.k = int(obs["history"])
        self.action_dim = int(c["policy"]["action_dim"])
        self.se = c.get("se_feedback")

    def reset(self, data: mujoco.MjData, command: np.ndarray | None) -> None:
        self.last_action = np.zeros(self.action_dim)
        frame = self.frame(data, command)
        self.history = [frame] * self.k
        self.z_prev = np.array(self.se["initial"], dtype=np.float64) if self.se else None

    def frame(self, data: mujoco.MjData, command: np.ndarray | None) -> np.ndarray:
        parts = []
        for f in self.contract["observation"]["frame"]:
            name = f["term"]
            if name == "projected_gravity":  # gravity's direction in the pelvis frame
                quat = data.qpos[self.base_q + 3 : self.base_q + 7]
                conj = quat * np.array([1.0, -1.0, -1.0, -1.0]) / np.linalg.norm(quat)
                g = np.zeros(3)
                mujoco.mju_rotVecQuat(g, np.array([0.0, 0.0, -1.0]), conj)
                parts.append(g)
            elif name == "ang_vel":  # the free joint's angular velocity is in the pelvis frame
                parts.append(data.qvel[self.base_v + 3 : self.base_v + 6].copy())
            elif name == "q_rel":
                parts.append(data.qpos[self.qadr] - self.default)
            elif name == "qd":
                parts.append(data.qvel[self.dadr].copy())
            elif name == "last_action":
                parts.append(self.last_action.copy())
            elif name == "command":
                parts.append(np.asarray(command, dtype=np.float64))
            if parts[-1].shape[0] != f["size"]:
                raise ConfigError(f"term {name!r}: built {parts[-1].shape[0]} values, deploy.yaml says {f['size']}")
        return np.concatenate(parts)

    def act(self, data: mujoco.MjData, command: np.ndarray | None, first: bool) -> np.ndarray:
        """The action for the current state (`first`: the episode's first step, history already filled)."""
        if not first:
            self.history = self.history[1:] + [self.frame(data, command)]
        obs = np.concatenate(self.history + ([self.z_prev] if self.se else []))[None].astype(np.float32)
        action = self.policy(obs)[0].astype(np.float64)
        if self.se:
            self.z_prev = self.estimator(obs)[0].astype(np.float64)
        self.last_action = action
        return action

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, action: np.ndarray) -> None:
        """PD targets and gains of this control step, from deploy.yaml."""
        alpha = 1.0 / (1.0 + np.exp(-action[self.nu :])) if self.vs else np.ones(self.nu)
        model.actuator_gainprm[: self.nu, 0] = self.kp * alpha
        model.actuator_biasprm[: self.nu, 1] = -self.kp * alpha
        model.actuator_biasprm[: self.nu, 2] = -self.kd * alpha
        model.actuator_forcerange[: self.nu] = np.stack([-self.effort, self.effort], -1)
        data.ctrl[: self.nu] = self.default + self.scale * action[: self.nu]


def _onnx_callables(export_dir: Path, meta: dict[str, Any]):
    try:
        import onnxruntime as ort
    except ImportError:
        raise BlindDexError("play onnx=true needs onnxruntime: pip install -e \".[onnx]\"") from None
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    pol = ort.InferenceSession(str(export_dir / "policy.onnx"), opts)
    est = ort.InferenceSession(str(export_dir / "estimator.onnx"), opts) if meta["contract"].get("estimator") else None
    return (lambda x: pol.run(None, {"obs": x})[0]), (est and (lambda x: est.run(None, {"obs": x})[0]))


def _torch_callables(cfg, ckpt):
    from blinddex.export import NormalizedMLP, _actor_mlp

    nets = ckpt.networks(cfg["algo"])
    policy = NormalizedMLP(nets.actor_norm, _actor_mlp(nets)).eval()
    est = ckpt.estimator(cfg["estimator"])

    def call(module):
        def f(x):
            with torch.no_grad():
                return module(torch.from_numpy(x)).numpy()
        return f

    return call(policy), call(NormalizedMLP(est.input_norm, est.net, est.target_norm).eval())


def play_run(run_dir: Path, onnx: bool, episodes: int, seed: int, export_dir: Path | None = None,
             video: Path | None = None) -> dict[str, Any]:
    """Play `episodes` episodes in plain MuJoCo; returns {"episodes", "metrics", "seconds"}."""
    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.evaluate import task_metrics
    from blinddex.runs import read_run_config

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run={run_dir}: no such run directory")
    cfg = read_run_config(run_dir)
    export_dir = Path(export_dir) if export_dir else run_dir / "export"
    deploy = export_dir / "deploy.yaml"
    if not deploy.is_file():
        raise ConfigError(f"{deploy}: not found; export the run first (python -m blinddex.export run={run_dir})")
    meta = _read_deploy(deploy, run_dir)
    if video is not None:  # where the video goes is checked before the episodes are played
        from blinddex.render import check_gl

        cli.check_output(video, "video", make_parents=False, suffixes=(".mp4",))
        check_gl("play video=")
    if onnx:
        policy, estimator = _onnx_callables(export_dir, meta)
    else:
        policy, estimator = _torch_callables(cfg, Checkpoint.load(run_dir / "checkpoint.pt"))
    referee = make_env(cfg, num_envs=1, seed=seed, nthread=1, visual=True, backend="batch")
    frames: list[np.ndarray] = []
    t0 = time.monotonic()
    collected: dict[str, list[torch.Tensor]] = {}
    try:
        for _ in range(episodes):
            play_episode(referee, meta, policy, estimator, frames if video is not None else None)
            for key, value in referee.pop_episode_stats().items():
                if isinstance(value, torch.Tensor):
                    collected.setdefault(key, []).append(value[:1])
    finally:
        referee.close()
    episodes_out = {k: torch.cat(v) for k, v in collected.items()}
    if video is not None and frames:
        import imageio.v2 as imageio

        with imageio.get_writer(video, fps=50, codec="libx264", quality=7, macro_block_size=8) as w:
            for f in frames:
                w.append_data(f)
    return {"episodes": len(next(iter(episodes_out.values()))) if episodes_out else 0,
            "metrics": task_metrics(cfg["task"]["name"], episodes_out), "seconds": round(time.monotonic() - t0, 1),
            "source": "onnx" if onnx else "torch"}


def _read_deploy(deploy: Path, run_dir: Path) -> dict[str, Any]:
    """The export's deploy.yaml as a mapping with its contract; one error naming the file otherwise."""
    redo = f"export the run again (python -m blinddex.export run={run_dir})"
    try:
        meta = yaml.safe_load(deploy.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{deploy} is corrupt ({' '.join(str(exc).split())[:160]}); {redo}") from None
    except OSError as exc:
        raise ConfigError(f"{deploy} is unreadable ({exc.strerror or exc}); {redo}") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("contract"), dict) or "variant" not in meta:
        raise ConfigError(f"{deploy} is not an export's deploy.yaml (no 'contract' mapping or 'variant'); {redo}")
    return meta


def play_episode(referee, meta, policy, estimator, frames: list | None = None) -> list[np.ndarray]:
    """One episode: the referee draws the start, the controller acts on a plain MjData; returns the actions
    (and, with `frames`, appends rendered frames to it, up to 12 s in all)."""
    referee.pop_episode_stats()
    referee.reset()
    model = referee.sim.get_model(0)  # this episode's drawn masses, frictions, object sizes
    data = mujoco.MjData(model)
    referee.sim.get_data(0, data)
    mujoco.mj_forward(model, data)
    ctrl = Controller(meta, model, policy, estimator)
    ctrl.reset(data, _command(referee))
    renderer = mujoco.Renderer(model, 360, 360) if frames is not None and len(frames) < 50 * 12 else None
    actions = []
    for step in range(referee.max_episode_steps):
        action = ctrl.act(data, _command(referee), first=step == 0)
        actions.append(action)
        # the referee's events act on the current state (a push), then the physics runs here
        _copy_state(data, referee)
        referee.begin_step(torch.as_tensor(action, dtype=torch.float32)[None])
        _copy_state_back(referee, data)
        ctrl.apply(model, data, action)
        failed = _step_physics(model, data, ctrl.decimation, referee.max_qvel)
        _copy_state(data, referee)
        referee.sim.forward()  # body poses at the new state (training ends its steps at mjSTAGE_VEL too) ...
        # ... and, as in training, the contact sensors and actuator forces of the last physics substep, with the
        # torques this controller applied
        referee._sensordata[0] = torch.from_numpy(data.sensordata)
        referee._actuator_force[0] = torch.from_numpy(data.actuator_force)
        out = referee.finish_step(torch.tensor([failed]))
        if renderer is not None and len(frames) < 50 * 12:
            renderer.update_scene(data, camera=_camera(referee))
            frames.append(renderer.render().copy())
        if bool(out["done"].any()):
            break
    if renderer is not None:
        renderer.close()
    return actions


def _step_physics(model, data, nstep: int, max_qvel: float) -> bool:
    """`nstep` physics steps; True when the simulation failed as the training env counts it: MuJoCo raised
    or warned (it then silently resets the data to qpos0), or the state is not finite or too fast."""
    for w in data.warning:
        w.number = 0
    try:
        mujoco.mj_step(model, data, nstep=nstep)
    except Exception:  # noqa: BLE001
        return True
    warned = any(w.number > 0 for w in data.warning)
    return bool(warned or not np.isfinite(data.qpos).all() or (np.abs(data.qvel) > max_qvel).any())


def _command(referee) -> np.ndarray | None:
    cmd = getattr(referee.task.state, "command", None)  # a walking task's velocity command
    return None if cmd is None else cmd[0].double().numpy()


def _camera(referee):
    cam = mujoco.MjvCamera()
    view = referee.task.camera
    if "lookat" in view:
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = view["lookat"]
    else:
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = referee.robot.base_body
    cam.distance, cam.elevation, cam.azimuth = view["distance"], view["elevation"], view["azimuth"]
    return cam


def _copy_state(data: mujoco.MjData, referee) -> None:
    """MuJoCo's state into the referee's simulation (positions, velocities)."""
    referee._qpos[0] = torch.from_numpy(data.qpos)
    referee._qvel[0] = torch.from_numpy(data.qvel)
    referee.refresh(forward=False)


def _copy_state_back(referee, data: mujoco.MjData) -> None:
    """The referee's state (after its events) into MuJoCo's."""
    data.qpos[:] = referee._qpos[0].numpy()
    data.qvel[:] = referee._qvel[0].numpy()


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    args = cli.parse(
        argv, "python -m blinddex.play", __doc__,
        cli.Key("run", type=Path, positional=True, required=True, help="the run directory (exported first)"),
        cli.Key("onnx", True, "run the exported ONNX files (false: the checkpoint's torch networks)", switch=True),
        cli.Key("episodes", 20, "episodes to play", type=cli.positive(int), metavar="N"),
        cli.Key("seed", 1000, "the referee's seed (start states, pushes, object placement)",
                type=cli.non_negative_int, metavar="N"),
        cli.Key("export", None, "the export directory (default: <run>/export)", type=Path, metavar="DIR"),
        cli.Key("video", None, "write an MP4 of the first 12 s played (default: none)", type=Path, metavar="MP4"))
    from blinddex.evaluate import format_metrics

    result = play_run(args.run, args.onnx, args.episodes, args.seed, args.export, args.video)
    print(f"played {result['episodes']} episodes ({result['source']}, plain MuJoCo) in {result['seconds']} s")
    print("  " + format_metrics(result["metrics"]))


if __name__ == "__main__":
    main()
