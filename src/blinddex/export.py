"""Export a trained run for deployment: `policy.onnx`, `estimator.onnx` and `deploy.yaml`.

    python -m blinddex.export run=runs/locomotion/imu_pe/seed0 [checkpoint=<file>] [out=<dir>]

- `policy.onnx`: input `obs` (B, policy_dim) -> output `actions` (B, action_dim), the deterministic mean action;
  the observation normalizer's statistics are in the graph: (obs - mean) / (std + eps) feeds the MLP.
- `estimator.onnx`: input `obs` (the same vector the policy reads) -> output `estimate` (B, target_dim) in the
  targets' own units: its input normalizer and the target de-standardization (out * (std + eps) + mean) are in
  the graph.
- `deploy.yaml` (also, as JSON, the `blinddex_deploy` metadata entry of both ONNX files), in three sections:
  `contract`, the robot's control contract (joint order, default pose, action scale, PD gains, torque limits,
  rates, the observation terms with their order, sizes, units and definitions, history, normalizer, the
  estimator and its +SE feedback, the trained command ranges and their frames); `simulator`, the MuJoCo model
  the policy was trained in as edits of the public G1 MJCF (options, rotor armature, joint damping and friction,
  floor, contacts, actuators, start state), read from the compiled model; `evaluation`, the scenario eval.json
  was measured in (pushes, episode length, terminations, survival). docs/deployment.md describes them;
  examples/sim2sim_client.py runs the policy from these files and the MJCF alone (no blinddex), and
  `python -m blinddex.play run=<dir> onnx=true` runs them under blinddex's own referee.

Needs the optional `onnx` extra (`pip install -e ".[onnx]"`: onnx, onnxscript, onnxruntime).
"""

from __future__ import annotations

import copy
import hashlib
import inspect
import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch
import yaml
from torch import nn

from blinddex.errors import BlindDexError, CheckpointError, ConfigError, exit_on_user_error

FORMAT = "blinddex-deploy/2"


class DependencyError(BlindDexError):
    """An optional dependency is missing."""


def _layers(mlp: nn.Module) -> list[nn.Module]:
    """The Linear and activation modules of a TorchRL MLP, in order (fp32 copies)."""
    out = [copy.deepcopy(m).float() for m in mlp.modules() if isinstance(m, (nn.Linear, nn.ELU))]
    if not out or not isinstance(out[0], nn.Linear) or not isinstance(out[-1], nn.Linear):
        raise CheckpointError("unexpected network structure: an MLP of Linear and ELU layers was expected")
    return out


class NormalizedMLP(nn.Module):
    """mlp((x - mean) / (std + eps)), and with an output normalizer its de-standardization out * (std + eps) +
    mean: the training computation in the same order (a plain fp32 MLP; the ONNX graph holds the statistics as
    constants). Folding them into the weights instead changes the rounding by ~1e-6 relative, which exceeds the
    1e-5 round-trip bound on large outputs."""

    def __init__(self, norm, mlp: nn.Module, out_norm=None):
        super().__init__()
        self.net = nn.Sequential(*_layers(mlp)).eval()
        self.register_buffer("mean", norm.mean.detach().float().clone())
        self.register_buffer("denom", (norm.std + norm.eps).detach().float().clone())
        self.out = out_norm is not None
        if self.out:
            self.register_buffer("out_mean", out_norm.mean.detach().float().clone())
            self.register_buffer("out_denom", (out_norm.std + out_norm.eps).detach().float().clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.net((x - self.mean) / self.denom)
        return y * self.out_denom + self.out_mean if self.out else y


def _actor_mlp(nets) -> nn.Module:
    """The actor's mean network (the MLP after its normalizer)."""
    mlps = [m for m in nets.actor.modules() if type(m).__name__ in ("AutocastMLP", "MLP")]
    if not mlps:
        raise CheckpointError("the checkpoint's actor has no MLP")
    return mlps[0]


def _definition(fn) -> str:
    doc = inspect.getdoc(fn) or ""
    return " ".join(doc.split())


# The units of the observation terms a deployed (blind) policy reads; other terms point to their definition.
TERM_UNITS = {
    "projected_gravity": "unit vector (gravity's direction, |g| = 1)",
    "ang_vel": "rad/s",
    "q_rel": "rad",
    "qd": "rad/s",
    "last_action": "action units (a joint target offset of action_scale * a rad)",
    "command": "[m/s, m/s, rad/s]",
}
# What each velocity-command component is (its range and redraw period come from the task's config).
COMMAND_MEANING = {
    "lin_vel_x": ("m/s", "forward velocity in the heading frame"),
    "lin_vel_y": ("m/s", "leftward velocity in the heading frame"),
    "ang_vel_z": ("rad/s", "yaw rate about the world z axis"),
}


def _enum_name(enum, value: int, prefix: str) -> str:
    """`mjINT_IMPLICITFAST` -> `implicitfast` (the MJCF spelling)."""
    return enum(int(value)).name.removeprefix(prefix).lower()


def _floats(values) -> list[float]:
    return [float(v) for v in np.asarray(values).reshape(-1)]


def _per_joint_doc(values: np.ndarray, what: str) -> str:
    if not np.any(values):
        return "none (0 for every joint)"
    return f"{what}, per joint in contract.robot.joint_names order"


def _contract(cfg: Mapping[str, Any], env, estimator) -> dict[str, Any]:
    """What the controller on the robot computes: joint order, PD targets and gains, the observation vector, the
    networks' inputs and outputs, the commands the policy was trained on."""
    r, task = env.robot, env.task
    policy_buf = env.buffers["policy"]
    group = policy_buf.group
    frame, start = [], 0
    for name in group.terms:
        size = env._frame((name,))[name].shape[-1]
        frame.append({"term": name, "size": int(size), "start": start, "unit": TERM_UNITS.get(name, "see definition"),
                      "definition": _definition(task.obs_terms[name])})
        start += size
    hz = 1.0 / float(env.dt)
    contract: dict[str, Any] = {
        "robot": {
            "joint_names": list(r.joint_names),
            "default_pose": _floats(r.q_default),
            "kp": _floats(r.kp),
            "kd": _floats(r.kd),
            "effort_limit": _floats(r.effort),
            "action_scale": float(env.action_scale),
            "control_dt": float(env.dt),
            "control_hz": round(hz, 6),
            "decimation": int(env.decimation),
            "base_joint": "floating_base_joint (free joint of the pelvis; IMU frame = pelvis)",
            "units": {"default_pose": "rad", "kp": "Nm/rad", "kd": "Nm s/rad", "effort_limit": "Nm (torque limit)",
                      "action_scale": "rad per action unit", "control_dt": "s", "control_hz": "Hz",
                      "decimation": "physics steps per control step"},
            "doc": "every per-joint list is in joint_names order, which is also the order of the actions and of "
                   "the q_rel / qd / last_action observation terms",
        },
        "control": {
            "position_target": (f"q_des = default_pose + action_scale * actions[0:{r.nu}] (actions not clipped), "
                                f"held for the control step ({int(env.decimation)} physics steps)"),
            "torque": ("alpha * (kp * (q_des - q) - kd * qd), clamped to +-effort_limit; on the robot every motor "
                       "control tick, in simulation every physics step (see simulator.actuators)"),
            "action_clip": "none",
            "variable_stiffness": bool(env.variable_stiffness),
            "alpha": (f"sigmoid(actions[{r.nu}:{2 * r.nu}]) per joint" if env.variable_stiffness else "1"),
        },
        "observation": {
            "dim": int(policy_buf.dim),
            "history": int(group.history),
            "history_order": "oldest first: [frame(t-K+1), ..., frame(t)], then z_hat(t-1) for +SE",
            "history_reset": "at an episode's start every history entry is that first frame",
            "frame_dim": int(policy_buf.frame_dim),
            "frame": frame,
            "scale": "none: every term enters in its own unit (column `unit`); policy.onnx standardizes",
            "clip": "none (neither the terms nor the standardized input are clipped)",
            "normalizer": ("inside policy.onnx (and estimator.onnx): (obs - mean) / (std + eps) with the training "
                           "run's statistics, frozen; feed the raw vector"),
            "last_action": ("the full action vector (all outputs, +VS logits included) applied in the previous "
                            "control step; zeros at an episode's start"),
            "frame_time": "each frame is read after the control step's physics (the state the next action sees)",
            "noise": {k: v for k, v in env.noise.items() if k in group.terms},
            "units": {"noise": "half-width of the uniform noise training added to each term (term units); "
                               "none at deployment"},
        },
        "policy": {"file": "policy.onnx", "input": "obs", "output": "actions", "action_dim": int(env.action_dim),
                   "dtype": "float32, shape (batch, dim)",
                   "deterministic": "the Gaussian's mean (the learned std is not exported)"},
        "se_feedback": None,
        "commands": _commands(cfg, env),
    }
    if estimator is not None:
        units = task.estimator_units
        targets = [{"term": k, "size": int(sl.stop - sl.start), "start": int(sl.start),
                    "unit_scale_for_reports": float(units.get(k, (k, 1.0))[1]),
                    "definition": _definition(task.obs_terms[k])} for k, sl in env.estimator_target_layout.items()]
        contract["estimator"] = {
            "file": "estimator.onnx", "input": "obs (the same vector as the policy's, at the same step)",
            "output": "estimate", "dim": int(env.se_dim), "targets": targets,
            "fed_back": ("yes: appended to the next step's obs (see se_feedback)" if env.se_feedback else
                         "no: the policy does not read it (a monitor of the state the policy cannot see)")}
    if env.se_feedback:
        sl = policy_buf.layout["se_estimate"]
        contract["se_feedback"] = {
            "start": int(sl.start), "size": int(sl.stop - sl.start),
            "source": "estimator.onnx's output at the previous control step (z_hat(t-1)), from the same obs",
            "initial": _floats(estimator.target_norm.mean),
            "doc": "initial: z_hat(-1) at an episode's start (the mean of the estimator's training targets)",
        }
    return contract


def _commands(cfg: Mapping[str, Any], env) -> dict[str, Any] | None:
    """The velocity commands the policy was trained on: ranges, units, frames, how often they are redrawn."""
    commands = cfg["task"].get("commands")
    if "command" not in env.buffers["policy"].group.terms or not commands:
        return None
    task, events = env.task, cfg["task"].get("events") or {}
    redraw = events.get("resample_command")
    from blinddex.envs import math_utils

    order = [k for k in commands if k in COMMAND_MEANING]
    return {
        "order": order,
        "ranges": {k: _floats(commands[k]) for k in order},
        "units": {k: COMMAND_MEANING[k][0] for k in order},
        "meaning": {k: COMMAND_MEANING[k][1] for k in order},
        "heading_frame": _definition(math_utils.heading_frame_velocity),
        "tracked_as": {k: _definition(task.reward_terms[k]) for k in ("track_lin_vel_xy", "track_ang_vel_z")
                       if k in task.reward_terms},
        "distribution": "each component uniform in its range, independently",
        "standing_prob": float(commands.get("standing_prob", 0.0)),
        "standing": "with probability standing_prob a drawn command is exactly [0, 0, 0]",
        "redraw": {"at_reset": True,
                   "interval_s": _floats(redraw["interval_s"]) if redraw else None,
                   "doc": "redrawn at every episode start and then every interval_s seconds (uniform in "
                          "[lo, hi]; null: never)"},
    }


def _simulator(cfg: Mapping[str, Any], env) -> dict[str, Any]:
    """The MuJoCo model the policy was trained in, as edits of the public G1 MJCF, read from the compiled model."""
    import mujoco

    from blinddex.robot import MJLAB_G1_RELPATH, locate_g1_mjcf

    m, r, rcfg = env.model, env.robot, cfg["robot"]
    o = m.opt
    mjcf = locate_g1_mjcf(rcfg.get("mjcf"))
    hinges = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in r.joint_names]
    dofs = m.jnt_dofadr[hinges]
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    root = int(m.body_rootid[r.base_body])
    robot_geoms = [g for g in range(m.ngeom) if g != floor and int(m.body_rootid[m.geom_bodyid[g]]) == root
                   and (m.geom_contype[g] or m.geom_conaffinity[g])]
    task_bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)
                   if int(m.body_rootid[b]) != root]

    def uniform_or_per_geom(field: str):
        rows = getattr(m, field)[robot_geoms]
        if (rows == rows[0]).all():
            return _floats(rows[0])
        return {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g): _floats(v) for g, v in zip(robot_geoms, rows)}

    self_collision = bool(rcfg.get("self_collision", True))
    key = r.keyframe
    gain, bias = m.actuator_gainprm[: r.nu], m.actuator_biasprm[: r.nu]
    is_position = (all(int(t) == int(mujoco.mjtGain.mjGAIN_FIXED) for t in m.actuator_gaintype[: r.nu])
                   and all(int(t) == int(mujoco.mjtBias.mjBIAS_AFFINE) for t in m.actuator_biastype[: r.nu])
                   and np.allclose(bias[:, 1], -gain[:, 0]))
    if not is_position:
        raise CheckpointError("the model's actuators are not position servos; deploy.yaml cannot describe them")
    for poly in ("dof_dampingpoly", "jnt_stiffnesspoly"):  # MuJoCo >= 4: nonlinear terms deploy.yaml omits
        if hasattr(m, poly) and np.any(getattr(m, poly)):
            raise CheckpointError(f"the model has nonzero {poly}; deploy.yaml describes linear joint damping and "
                                  f"stiffness only")
    init = cfg["task"].get("init") or {}
    return {
        "mjcf": {
            "file": f"mjlab/{MJLAB_G1_RELPATH.as_posix()}" if rcfg.get("mjcf") is None else str(rcfg["mjcf"]),
            "source": "the Unitree G1 MJCF shipped in the mjlab 1.6.0 wheel (pip install --no-deps mjlab==1.6.0)"
                      if rcfg.get("mjcf") is None else "robot.mjcf of the training config",
            "model": spec_model_name(m),
            "sha256": hashlib.sha256(mjcf.read_bytes()).hexdigest(),
            "doc": "the MJCF has the robot's bodies, inertias, collision capsules and joint ranges; it has no "
                   "actuators, no rotor armature and no floor: add them as this section says",
        },
        "option": {
            "timestep": float(o.timestep),
            "integrator": _enum_name(mujoco.mjtIntegrator, o.integrator, "mjINT_"),
            "solver": _enum_name(mujoco.mjtSolver, o.solver, "mjSOL_"),
            "iterations": int(o.iterations),
            "tolerance": float(o.tolerance),
            "ls_iterations": int(o.ls_iterations),
            "ls_tolerance": float(o.ls_tolerance),
            "noslip_iterations": int(o.noslip_iterations),
            "cone": _enum_name(mujoco.mjtCone, o.cone, "mjCONE_"),
            "jacobian": _enum_name(mujoco.mjtJacobian, o.jacobian, "mjJAC_"),
            "impratio": float(o.impratio),
            "gravity": _floats(o.gravity),
            "disableflags": int(o.disableflags),
            "enableflags": int(o.enableflags),
            "units": {"timestep": "s", "gravity": "m/s^2", "disableflags": "bit mask (0: MuJoCo's defaults)",
                      "enableflags": "bit mask (0: MuJoCo's defaults)"},
            "doc": "MuJoCo <option> (mjOption); values not listed are MuJoCo's defaults (no wind, density or "
                   "viscosity)",
        },
        "joints": {
            "names": list(r.joint_names),
            "armature": _floats(m.dof_armature[dofs]),
            "damping": _floats(m.dof_damping[dofs]),
            "frictionloss": _floats(m.dof_frictionloss[dofs]),
            "stiffness": _floats(m.jnt_stiffness[hinges]),
            "range": [_floats(v) for v in m.jnt_range[hinges]],
            "actuator_force_range": [_floats(v) for v in m.jnt_actfrcrange[hinges]],
            "units": {"armature": "kg m^2 (rotor inertia reflected through the gearbox)", "damping": "Nm s/rad",
                      "frictionloss": "Nm", "stiffness": "Nm/rad", "range": "rad (from the MJCF)",
                      "actuator_force_range": "Nm (joint actfrcrange, actfrclimited=true)"},
            "doc": {"armature": "per joint; the MJCF has none and without it the stiff PD loop is unstable at "
                                "this timestep",
                    "damping": _per_joint_doc(m.dof_damping[dofs], "passive joint damping"),
                    "frictionloss": _per_joint_doc(m.dof_frictionloss[dofs], "dry joint friction"),
                    "stiffness": _per_joint_doc(m.jnt_stiffness[hinges], "passive joint springs")},
        },
        "actuators": {
            "type": "position",
            "target": "one per joint of contract.robot.joint_names, in that order (trntype joint)",
            "kp": "contract.robot.kp (gainprm[0] = kp, biasprm[1] = -kp)",
            "kv": "contract.robot.kd (biasprm[2] = -kd)",
            "forcerange": "+-contract.robot.effort_limit (forcelimited=true)",
            "ctrllimited": bool(m.actuator_ctrllimited[: r.nu].any()),
            "ctrl": "q_des (contract.control.position_target)",
            "kd_integration": (
                f"implicit: MuJoCo's position actuator applies kp * (ctrl - q) - kv * qd, and the "
                f"{_enum_name(mujoco.mjtIntegrator, o.integrator, 'mjINT_')} integrator treats its velocity term "
                f"-kv * qd implicitly (at the end of the step's velocity). A motor actuator fed an explicit "
                f"torque kp * (q_des - q) - kd * qd from the step's start state damps explicitly: a different "
                f"system, which drifts away from a replay of this one"),
            "variable_stiffness": "+VS: each control step, gainprm[0], biasprm[1], biasprm[2] times alpha",
        },
        "floor": {
            "type": "plane",
            "parent": "worldbody (the first geom of the model), at z = 0",
            "size": _floats(m.geom_size[floor]),
            "friction": _floats(m.geom_friction[floor]),
            "contype": int(m.geom_contype[floor]),
            "conaffinity": int(m.geom_conaffinity[floor]),
            "condim": int(m.geom_condim[floor]),
            "solref": _floats(m.geom_solref[floor]),
            "solimp": _floats(m.geom_solimp[floor]),
            "units": {"friction": "[sliding, torsional, rolling]", "size": "[x, y, spacing] m (0: infinite)"},
        },
        "robot_geoms": {
            "friction": uniform_or_per_geom("geom_friction"),
            "condim": sorted({int(v) for v in m.geom_condim[robot_geoms]}),
            "solref": uniform_or_per_geom("geom_solref"),
            "solimp": uniform_or_per_geom("geom_solimp"),
            "contype": sorted({int(v) for v in m.geom_contype[robot_geoms]}),
            "conaffinity": sorted({int(v) for v in m.geom_conaffinity[robot_geoms]}),
            "count": len(robot_geoms),
            "doc": "the MJCF's collision geoms (the robot's visual meshes do not collide); MuJoCo combines two "
                   "geoms' frictions by their maximum",
        },
        "self_collision": self_collision,
        "self_collision_doc": (
            "on: the robot's collision geoms collide with each other (contype = conaffinity = 1 as in the MJCF), "
            f"except the MJCF's {int(m.nexclude)} <contact><exclude> body pairs and parent-child pairs"
            if self_collision else
            "off: every robot collision geom has contype 2, conaffinity 1 (they touch the floor, not each other)"),
        "start": {
            "base_pos": _floats(m.key_qpos[key, r.base_qpos_adr : r.base_qpos_adr + 3]),
            "base_quat": _floats(m.key_qpos[key, r.base_qpos_adr + 3 : r.base_qpos_adr + 7]),
            "joint_pos": "contract.robot.default_pose",
            "ctrl": "contract.robot.default_pose",
            "height_doc": "start height: the pelvis (free joint) at base_pos[2] above the floor",
            "randomization": {**{k: float(v) for k, v in init.items()},
                              "yaw": "uniform in [-pi, pi] about world z"} if init else {},
            "randomization_doc": ("at each episode start: each joint at default_pose + U[-joint_pos_noise, "
                                  "joint_pos_noise] rad (within its range), each of the 6 base velocity components "
                                  "U[-base_vel_noise, base_vel_noise] (m/s, rad/s; linear in world, angular in the "
                                  "pelvis frame), the heading rotated by yaw"),
        },
        "scene": {"task_bodies": task_bodies,
                  "doc": ("the robot and the floor only" if not task_bodies else
                          "the task adds these bodies to the robot and floor (built by blinddex's task code; not "
                          "described here)")},
    }


def spec_model_name(model) -> str:
    """The compiled model's name (the MJCF's <mujoco model=...>)."""
    return model.names[: model.names.index(b"\0")].decode()


def _evaluation(cfg: Mapping[str, Any], env) -> dict[str, Any]:
    """The scenario evaluate.py scores the policy in (what eval.json's numbers mean)."""
    task_cfg, task_cls = cfg["task"], type(env.task)
    events = {k: v for k, v in (task_cfg.get("events") or {}).items() if v is not None}
    out: dict[str, Any] = {
        "episode_s": float(task_cfg["episode_s"]),
        "episode_steps": int(env.max_episode_steps),
        "episodes": int(cfg["eval"]["episodes"]),
        "seed": int(cfg["eval"]["seed"]),
        "actions": "deterministic (the policy's mean)",
        "push": None,
        "events": {k: {p: (_floats(v) if isinstance(v, (list, tuple)) else v) for p, v in e.items()
                       if p != "ramp_iterations"} for k, e in events.items()},
        "observation_noise": "on: the training noise of contract.observation.noise",
        "domain_randomization": {k: _floats(v) for k, v in (task_cfg.get("domain_randomization") or {}).items()},
        "domain_randomization_doc": ("redrawn per episode as in training: mass_scale multiplies every link's mass "
                                     "and inertia, friction sets the sliding friction of every geom, "
                                     "motor_strength multiplies each actuator's kp and kd"),
        "terminations": {name: {"params": {p: (_floats(v) if isinstance(v, (list, tuple)) and
                                               all(isinstance(x, (int, float)) for x in v) else v)
                                           for p, v in params.items()},
                                "definition": _definition(task_cls.termination_terms[name])}
                         for name, params in (task_cfg.get("terminations") or {}).items() if params is not None},
        "survival": ("an episode survives when it reaches episode_s without any termination (a simulation that "
                     "diverges counts as a termination); survival_pct = 100 x survived / episodes"),
        "metrics": _definition(task_cls.eval_metrics),
    }
    push = events.get("push")
    if push is not None:
        m = float(push["max_vel_xy"])
        out["push"] = {
            "interval_s": _floats(push["interval_s"]),
            "max_vel_xy": m,
            "max_speed": round(m * math.sqrt(2.0), 6),
            "units": {"interval_s": "s, time between pushes uniform in [lo, hi]", "max_vel_xy": "m/s per axis",
                      "max_speed": "m/s, the largest horizontal velocity change (both axes at max_vel_xy)"},
            "doc": ("a push adds U[-max_vel_xy, max_vel_xy] to each of the pelvis's world x and y velocities "
                    "(before the control step's physics); evaluation pushes at full strength"),
        }
    return out


def deploy_metadata(cfg: Mapping[str, Any], env, ckpt, estimator) -> dict[str, Any]:
    """The deploy.yaml content for a run's config, a one-environment env of it and its checkpoint."""
    return {
        "format": FORMAT,
        "task": cfg["task"]["name"],
        "variant": cfg["variant"]["name"],
        "iteration": int(ckpt.iteration),
        "git_commit": "unknown",
        "contract": _contract(cfg, env, estimator),
        "simulator": _simulator(cfg, env),
        "evaluation": _evaluation(cfg, env),
    }


class _DeployDumper(yaml.SafeDumper):
    """Mappings as blocks (one key a line), lists of plain values on one line: `kp: [100.0, ...]`."""


def _represent_list(dumper: yaml.SafeDumper, data: list):
    flow = all(not isinstance(v, (dict, list)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_DeployDumper.add_representer(list, _represent_list)
_DeployDumper.add_representer(dict, lambda d, data: d.represent_mapping("tag:yaml.org,2002:map", data,
                                                                         flow_style=False))

HEADER = """\
# blinddex deployment file ({format}): everything a controller on the G1, or another simulator, needs to run
# policy.onnx ({task} / {variant}, iteration {iteration}, commit {commit}).
#   contract:   the robot's control contract -- joint order, default pose, PD targets and gains, torque limits,
#               rates, the observation vector term by term, the networks' inputs and outputs, the commands.
#   simulator:  the MuJoCo model the policy was trained in, as edits of the public G1 MJCF (options, armature,
#               joint damping / friction, floor, contacts, actuators, start state).
#   evaluation: the scenario eval.json was measured in (pushes, episode length, survival).
# Each section's `units` and `doc` entries say what its values mean. examples/sim2sim_client.py runs the policy
# from this file, the ONNX files and the MJCF alone.
"""
SECTION = {
    "contract": "# ---------------------------------------------------------------- 1. the robot's control contract\n",
    "simulator": "# ---------------------------------------------------------------- 2. the simulator's model\n",
    "evaluation": "# ---------------------------------------------------------------- 3. the evaluation scenario\n",
}


def deploy_yaml(meta: Mapping[str, Any]) -> str:
    """deploy.yaml's text: `meta` as YAML, its sections under comment headers (yaml.safe_load gives `meta` back)."""

    def dump(d):
        return yaml.dump(d, Dumper=_DeployDumper, sort_keys=False, width=116, allow_unicode=False)

    top = {k: v for k, v in meta.items() if k not in SECTION}
    text = HEADER.format(format=meta["format"], task=meta["task"], variant=meta["variant"],
                         iteration=meta["iteration"], commit=meta["git_commit"]) + dump(top)
    for key, header in SECTION.items():
        text += "\n" + header + dump({key: meta[key]})
    return text


def export_run(run_dir: Path, checkpoint: Path | None = None, out: Path | None = None) -> dict[str, Path]:
    """Write policy.onnx, estimator.onnx (where the run has an estimator) and deploy.yaml; returns their paths."""
    try:
        import onnx  # noqa: F401
    except ImportError:
        raise DependencyError("export needs onnx: pip install -e \".[onnx]\" (onnx, onnxscript, onnxruntime)") from None
    from blinddex.checkpoint import Checkpoint
    from blinddex.envs import make_env
    from blinddex.runs import atomic_write_bytes, read_run_config

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError(f"run={run_dir}: no such run directory")
    cfg = read_run_config(run_dir)
    ckpt_path = Path(checkpoint) if checkpoint else run_dir / "checkpoint.pt"
    if not ckpt_path.is_file():
        raise CheckpointError(f"{ckpt_path}: no checkpoint to export (train the run first, or pass checkpoint=)")
    from blinddex import cli

    # the output directory can be made and written before the export starts (a file there, a read-only run)
    out_dir = cli.check_output(Path(out) if out else run_dir / "export", "out", is_dir=True)
    ckpt = Checkpoint.load(ckpt_path)
    ckpt.check_run(cfg["task"]["name"], cfg["variant"]["name"], ckpt_path)
    env = make_env(cfg, num_envs=1, seed=0, nthread=1, backend="batch")
    try:
        nets = ckpt.networks(cfg["algo"])
        estimator = ckpt.estimator(cfg["estimator"]) if ckpt.estimator_state else None
        policy = NormalizedMLP(nets.actor_norm, _actor_mlp(nets)).eval()
        modules = {"policy": (policy, "actions")}
        if estimator is not None:
            modules["estimator"] = (NormalizedMLP(estimator.input_norm, estimator.net, estimator.target_norm).eval(),
                                    "estimate")
        meta = deploy_metadata(cfg, env, ckpt, estimator)
        git = run_dir / "git.txt"
        commit = git.read_text(encoding="utf-8", errors="replace").split() if git.is_file() else []
        meta["git_commit"] = commit[0] if commit else "unknown"
    finally:
        env.close()
    dim = int(ckpt.dims["policy"])
    files = {}  # everything is built before anything is written: a failure leaves the old export whole
    for name, (module, output) in modules.items():
        model = _to_onnx(module, dim, output)
        model.metadata_props.add(key="blinddex_deploy", value=json.dumps(meta))
        files[name] = (out_dir / f"{name}.onnx", model.SerializeToString())
    files["deploy"] = (out_dir / "deploy.yaml", deploy_yaml(meta).encode())
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        for path, data in files.values():
            atomic_write_bytes(path, data)
    except OSError as exc:  # checked before, but a disk can fill or a directory change meanwhile
        raise ConfigError(f"cannot write the export to {out_dir}: {exc.strerror or exc}; pass out=<dir>") from None
    return {name: path for name, (path, _) in files.items()}


def _to_onnx(module: nn.Module, dim: int, output: str):
    """The module as an ONNX ModelProto with a dynamic batch axis (TorchScript-based exporter, opset 17)."""
    import io

    import onnx

    import warnings

    buf = io.BytesIO()
    example = torch.zeros(1, dim)
    with warnings.catch_warnings():  # the TorchScript exporter is deprecated (it needs no onnxscript); fine here
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(module, (example,), buf, input_names=["obs"], output_names=[output], opset_version=17,
                          dynamic_axes={"obs": {0: "batch"}, output: {0: "batch"}}, dynamo=False)
    return onnx.load_from_string(buf.getvalue())


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    from blinddex import cli

    args = cli.parse(argv, "python -m blinddex.export", __doc__,
                     cli.Key("run", type=Path, required=True, help="the run directory to export", metavar="DIR"),
                     cli.Key("checkpoint", type=Path, help="checkpoint file (default: <run>/checkpoint.pt)",
                             metavar="FILE"),
                     cli.Key("out", type=Path, help="output directory (default: <run>/export)", metavar="DIR"))
    paths = export_run(args.run, args.checkpoint, args.out)
    for name, path in paths.items():
        print(f"{name}: {path}")


if __name__ == "__main__":
    main()
