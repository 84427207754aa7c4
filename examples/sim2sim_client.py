"""Sim-to-sim client: run an exported blinddex policy in plain MuJoCo from `deploy.yaml`, the ONNX files and the
public Unitree G1 MJCF alone.

    python examples/sim2sim_client.py --export runs/locomotion/imu_pe/seed0/export \\
        --mjcf <site-packages>/mjlab/asset_zoo/robots/unitree_g1/xmls/g1.xml --episodes 20

It imports mujoco, numpy, onnxruntime, yaml and the standard library, never blinddex: it is written from the
file's contents, as a deployer or another simulator would use them.

- the model: the MJCF with the edits of deploy.yaml's `simulator` section (MuJoCo options, rotor armature, joint
  damping / friction loss, joint torque limits, the floor, contact settings, position actuators from the
  contract's gains);
- the controller: deploy.yaml's `contract` section (joint order, default pose, action scale, the observation
  vector term by term, history, the estimator's +SE feedback, +VS gains);
- the scenario: deploy.yaml's `evaluation` section (the start-state randomization, commands redrawn as in
  training, pushes, observation noise, domain randomization, terminations, episode length).
  `--scenario quiet` switches off every random perturbation (pushes, noise, randomization) and, with `--init`,
  starts from a given state: a replay bench.

It prints one line per episode and the survival over all. Only robot-alone scenes (the walking task) are
built here; a task that adds objects is refused.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime as ort
import yaml

KNOWN_TERMS = ("projected_gravity", "ang_vel", "command", "q_rel", "qd", "last_action")


class ClientError(Exception):
    """deploy.yaml asks for something this client does not implement, or a file is missing."""


# ---------------------------------------------------------------------------- the model
def build_model(mjcf: Path, deploy: dict) -> mujoco.MjModel:
    """The public MJCF with deploy.yaml's simulator section applied, compiled."""
    sim, robot = deploy["simulator"], deploy["contract"]["robot"]
    if sim["scene"]["task_bodies"]:
        bodies = ", ".join(sim["scene"]["task_bodies"])
        raise ClientError(f"task {deploy['task']!r} adds bodies to the scene ({bodies}); "
                          f"this client builds the robot and the floor only")
    digest = hashlib.sha256(mjcf.read_bytes()).hexdigest()
    if digest != sim["mjcf"]["sha256"]:
        print(f"warning: {mjcf} is not the MJCF the policy was trained with ({sim['mjcf']['file']}, "
              f"sha256 {sim['mjcf']['sha256'][:12]}...)", file=sys.stderr)
    spec = mujoco.MjSpec.from_file(str(mjcf))

    opt = sim["option"]
    enums = {"integrator": (mujoco.mjtIntegrator, "mjINT_"), "solver": (mujoco.mjtSolver, "mjSOL_"),
             "cone": (mujoco.mjtCone, "mjCONE_"), "jacobian": (mujoco.mjtJacobian, "mjJAC_")}
    for key, value in opt.items():
        if key in ("units", "doc"):
            continue
        if key in enums:
            enum, prefix = enums[key]
            value = getattr(enum, prefix + value.upper())
        setattr(spec.option, key, value)

    if not sim["self_collision"]:  # the robot touches the floor, not itself
        for geom in spec.geoms:
            if geom.contype or geom.conaffinity:
                geom.contype, geom.conaffinity = 2, 1
    geoms = sim["robot_geoms"]
    for geom in spec.geoms:  # the robot's collision geoms (the floor is added below)
        if not (geom.contype or geom.conaffinity):
            continue
        for key in ("friction", "solref", "solimp"):
            value = geoms[key]
            setattr(geom, key, value[geom.name] if isinstance(value, dict) else value)
        if len(geoms["condim"]) == 1:
            geom.condim = geoms["condim"][0]

    fl = sim["floor"]
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=fl["size"], friction=fl["friction"],
                            contype=fl["contype"], conaffinity=fl["conaffinity"], condim=fl["condim"],
                            solref=fl["solref"], solimp=fl["solimp"])

    joints = sim["joints"]
    by_name = {j.name: j for j in spec.joints}
    for i, name in enumerate(joints["names"]):
        j = by_name[name]
        j.armature = joints["armature"][i]
        j.damping = [joints["damping"][i], 0.0, 0.0]  # linear damping (MuJoCo 4's polynomial terms: none)
        j.frictionloss = joints["frictionloss"][i]
        j.stiffness = [joints["stiffness"][i], 0.0, 0.0]
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = joints["actuator_force_range"][i]

    if sim["actuators"]["type"] != "position":
        raise ClientError(f"simulator.actuators.type {sim['actuators']['type']!r}: this client builds position servos")
    for name, kp, kd, effort in zip(robot["joint_names"], robot["kp"], robot["kd"], robot["effort_limit"]):
        act = spec.add_actuator(name=name.removesuffix("_joint"), target=name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=kp, kv=kd)  # force = kp (ctrl - q) - kd qd, kd integrated implicitly
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-effort, effort]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return spec.compile()


# ---------------------------------------------------------------------------- the controller
class Controller:
    """deploy.yaml's contract: observations from MjData, the ONNX networks, PD targets and gains."""

    def __init__(self, deploy: dict, export: Path, model: mujoco.MjModel):
        c = deploy["contract"]
        self.c, r, obs = c, c["robot"], c["observation"]
        unknown = [f["term"] for f in obs["frame"] if f["term"] not in KNOWN_TERMS]
        if unknown:
            raise ClientError(f"the policy reads {', '.join(unknown)}, which this client does not measure")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        self.policy = ort.InferenceSession(str(export / c["policy"]["file"]), opts)
        self.estimator = (ort.InferenceSession(str(export / c["estimator"]["file"]), opts)
                          if c.get("estimator") else None)
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in r["joint_names"]]
        self.qadr, self.dadr = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
        base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, r["base_joint"].split()[0])
        self.bq, self.bv = int(model.jnt_qposadr[base]), int(model.jnt_dofadr[base])
        self.default = np.array(r["default_pose"])
        self.kp, self.kd = np.array(r["kp"]), np.array(r["kd"])
        self.scale, self.decimation, self.nu = float(r["action_scale"]), int(r["decimation"]), len(r["joint_names"])
        self.k, self.action_dim = int(obs["history"]), int(c["policy"]["action_dim"])
        self.vs, self.se = bool(c["control"]["variable_stiffness"]), c.get("se_feedback")
        self.noise: dict[str, float] = {}
        self.rng = np.random.default_rng(0)

    def frame(self, data: mujoco.MjData, command: np.ndarray | None) -> np.ndarray:
        parts = []
        for f in self.c["observation"]["frame"]:
            t = f["term"]
            if t == "projected_gravity":  # world gravity direction (0, 0, -1) in the pelvis frame
                quat = data.qpos[self.bq + 3 : self.bq + 7] / np.linalg.norm(data.qpos[self.bq + 3 : self.bq + 7])
                g = np.zeros(3)
                mujoco.mju_rotVecQuat(g, np.array([0.0, 0.0, -1.0]), quat * np.array([1.0, -1.0, -1.0, -1.0]))
                v = g
            elif t == "ang_vel":  # a free joint's angular velocity is in the body (pelvis) frame
                v = data.qvel[self.bv + 3 : self.bv + 6].copy()
            elif t == "q_rel":
                v = data.qpos[self.qadr] - self.default
            elif t == "qd":
                v = data.qvel[self.dadr].copy()
            elif t == "last_action":
                v = self.last_action.copy()
            else:  # command
                v = np.asarray(command, dtype=np.float64)
            if t in self.noise:
                v = v + self.rng.uniform(-self.noise[t], self.noise[t], v.shape)
            if v.shape != (f["size"],):
                raise ClientError(f"term {t}: {v.shape[0]} values, deploy.yaml says {f['size']}")
            parts.append(v)
        return np.concatenate(parts)

    def reset(self, data: mujoco.MjData, command) -> None:
        self.last_action = np.zeros(self.action_dim)
        self.history = [self.frame(data, command)] * self.k
        self.z_prev = np.array(self.se["initial"]) if self.se else None

    def act(self, data: mujoco.MjData, command, first: bool) -> np.ndarray:
        if not first:
            self.history = self.history[1:] + [self.frame(data, command)]
        obs = np.concatenate(self.history + ([self.z_prev] if self.se else []))[None].astype(np.float32)
        action = self.policy.run(None, {"obs": obs})[0][0].astype(np.float64)
        if self.se:
            self.z_prev = self.estimator.run(None, {"obs": obs})[0][0].astype(np.float64)
        self.last_action = action
        return action

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, action: np.ndarray, strength: np.ndarray) -> None:
        """PD targets, and the gains (motor strength x +VS alpha) of this control step."""
        alpha = 1.0 / (1.0 + np.exp(-action[self.nu :])) if self.vs else 1.0
        s = strength * alpha
        model.actuator_gainprm[: self.nu, 0] = self.kp * s
        model.actuator_biasprm[: self.nu, 1] = -self.kp * s
        model.actuator_biasprm[: self.nu, 2] = -self.kd * s
        data.ctrl[: self.nu] = self.default + self.scale * action[: self.nu]


# ---------------------------------------------------------------------------- the scenario
class Scenario:
    """deploy.yaml's evaluation section: start state, commands, pushes, randomization, terminations."""

    def __init__(self, deploy: dict, model: mujoco.MjModel, ctrl: Controller, rng: np.random.Generator,
                 quiet: bool):
        self.d, self.model, self.ctrl, self.rng, self.quiet = deploy, model, ctrl, rng, quiet
        ev = deploy["evaluation"]
        self.dt = float(deploy["contract"]["robot"]["control_dt"])
        self.steps = int(ev["episode_steps"])
        known = {"fall", "body_floor_contact"}
        if set(ev["terminations"]) - known:
            unknown = sorted(set(ev["terminations"]) - known)
            raise ClientError(f"terminations {unknown}: this client knows {sorted(known)}")
        self.terms = {k: v["params"] for k, v in ev["terminations"].items()}
        self.floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.fall_bodies = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b)
                            for b in self.terms.get("body_floor_contact", {}).get("bodies", [])}
        self.nominal = (model.body_mass.copy(), model.body_inertia.copy(), model.geom_friction.copy())
        self.strength = np.ones(ctrl.nu)
        ctrl.noise = {} if quiet else {k: float(v) for k, v in deploy["contract"]["observation"]["noise"].items()}
        ctrl.rng = rng

    def _countdown(self, interval) -> int:
        lo, hi = interval
        return max(1, math.ceil(self.rng.uniform(lo, hi) / self.dt - 1e-6))

    def draw_command(self) -> np.ndarray | None:
        c = self.d["contract"]["commands"]
        if c is None:
            return None
        cmd = np.array([self.rng.uniform(*c["ranges"][k]) for k in c["order"]])
        return cmd * 0.0 if self.rng.random() < c["standing_prob"] else cmd

    def reset(self, data: mujoco.MjData, init: dict | None) -> None:
        """A new episode: randomized physics, the start state (or `init`), the command, the event countdowns."""
        m, ev, ctrl = self.model, self.d["evaluation"], self.ctrl
        mass, inertia, friction = self.nominal
        m.body_mass[:], m.body_inertia[:], m.geom_friction[:] = mass, inertia, friction
        self.strength = np.ones(ctrl.nu)
        dr = {} if self.quiet else ev["domain_randomization"]
        if "mass_scale" in dr:
            scale = self.rng.uniform(*dr["mass_scale"], m.nbody)
            m.body_mass[:] = mass * scale
            m.body_inertia[:] = inertia * scale[:, None]
        if "friction" in dr:
            m.geom_friction[:, 0] = self.rng.uniform(*dr["friction"])
        if "motor_strength" in dr:
            self.strength = self.rng.uniform(*dr["motor_strength"], ctrl.nu)
        mujoco.mj_resetData(m, data)
        if "mass_scale" in dr:  # the quantities MuJoCo derives from the masses (as the compiler did)
            mujoco.mj_setConst(m, data)
        if init is not None:
            data.qpos[:], data.qvel[:] = init["qpos"], init["qvel"]
            self.command = None if init["command"].size == 0 else np.array(init["command"], dtype=np.float64)
        else:
            st = self.d["simulator"]["start"]
            rnd = {} if self.quiet else st["randomization"]
            yaw = self.rng.uniform(-math.pi, math.pi) if "yaw" in rnd else 0.0
            quat = np.zeros(4)
            mujoco.mju_mulQuat(quat, np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]),
                               np.array(st["base_quat"]))
            data.qpos[ctrl.bq : ctrl.bq + 7] = np.concatenate([st["base_pos"], quat])
            jn = float(rnd.get("joint_pos_noise", 0.0))
            lo, hi = np.array(self.d["simulator"]["joints"]["range"]).T
            data.qpos[ctrl.qadr] = np.clip(ctrl.default + self.rng.uniform(-jn, jn, ctrl.nu), lo, hi)
            bn = float(rnd.get("base_vel_noise", 0.0))
            data.qvel[ctrl.bv : ctrl.bv + 6] = self.rng.uniform(-bn, bn, 6)
            self.command = self.draw_command()
        data.ctrl[: ctrl.nu] = ctrl.default
        mujoco.mj_forward(m, data)
        events = {} if self.quiet else ev["events"]
        self.events = {k: (self._countdown(e["interval_s"]), e) for k, e in events.items()}

    def before_physics(self, data: mujoco.MjData) -> None:
        """The interval events of this control step: command redraws and pushes."""
        for name, (left, e) in list(self.events.items()):
            left -= 1
            if left <= 0:
                if name == "resample_command":
                    self.command = self.draw_command()
                elif name == "push":
                    m = float(e["max_vel_xy"])
                    data.qvel[self.ctrl.bv : self.ctrl.bv + 2] += self.rng.uniform(-m, m, 2)
                else:
                    raise ClientError(f"event {name!r}: this client knows resample_command and push")
                left = self._countdown(e["interval_s"])
            self.events[name] = (left, e)

    def terminated(self, data: mujoco.MjData) -> str | None:
        """The termination that ends the episode at this state, if any."""
        ctrl = self.ctrl
        if "fall" in self.terms:
            p = self.terms["fall"]
            quat = data.qpos[ctrl.bq + 3 : ctrl.bq + 7] / np.linalg.norm(data.qpos[ctrl.bq + 3 : ctrl.bq + 7])
            g = np.zeros(3)
            mujoco.mju_rotVecQuat(g, np.array([0.0, 0.0, -1.0]), quat * np.array([1.0, -1.0, -1.0, -1.0]))
            if g[2] > -math.cos(math.radians(p["max_tilt_deg"])) or data.qpos[ctrl.bq + 2] < p["min_base_height"]:
                return "fall"
        if "body_floor_contact" in self.terms:
            force = {b: np.zeros(3) for b in self.fall_bodies}
            f6 = np.zeros(6)
            for i in range(data.ncon):
                con = data.contact[i]
                pair = {int(con.geom1), int(con.geom2)}
                if self.floor not in pair:
                    continue
                other = (pair - {self.floor}).pop() if len(pair) == 2 else self.floor
                body = int(self.model.geom_bodyid[other])
                if body in force:
                    mujoco.mj_contactForce(self.model, data, i, f6)
                    force[body] += con.frame.reshape(3, 3).T @ f6[:3]  # contact frame -> world
            if any(np.linalg.norm(f) > self.terms["body_floor_contact"]["min_force"] for f in force.values()):
                return "body_floor_contact"
        return None


def step_physics(model: mujoco.MjModel, data: mujoco.MjData, nstep: int) -> bool:
    """`nstep` physics steps; False when MuJoCo warned (it then resets the state) or the state is not finite."""
    for w in data.warning:
        w.number = 0
    mujoco.mj_step(model, data, nstep=nstep)
    return not any(w.number > 0 for w in data.warning) and bool(np.isfinite(data.qpos).all())


def run_episode(model, data, ctrl: Controller, scenario: Scenario, steps: int, init: dict | None = None):
    """One episode of at most `steps` control steps; returns (steps run, how it ended, actions, qpos after each
    step's physics)."""
    scenario.reset(data, init)
    ctrl.reset(data, scenario.command)
    actions, qpos, ended = [], [], "time-out"
    for step in range(steps):
        action = ctrl.act(data, scenario.command, first=step == 0)
        scenario.before_physics(data)
        ctrl.apply(model, data, action, scenario.strength)
        ok = step_physics(model, data, ctrl.decimation)
        actions.append(action)
        qpos.append(data.qpos.copy())
        why = "diverged" if not ok else scenario.terminated(data)
        if why:
            ended = why
            break
    return len(actions), ended, np.array(actions), np.array(qpos)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--export", type=Path, required=True, help="directory of deploy.yaml and the ONNX files")
    ap.add_argument("--mjcf", type=Path, required=True, help="the public Unitree G1 MJCF (g1.xml)")
    ap.add_argument("--episodes", type=int, default=10, help="episodes to run (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="random seed of the scenario (default 0)")
    ap.add_argument("--scenario", choices=("evaluation", "quiet"), default="evaluation",
                    help="evaluation: deploy.yaml's evaluation scenario; quiet: no pushes, noise or randomization")
    ap.add_argument("--steps", type=int, default=None, help="control steps per episode (default: the episode length)")
    ap.add_argument("--init", type=Path, default=None,
                    help="an .npz with qpos, qvel and command: the start state of every episode")
    ap.add_argument("--record", type=Path, default=None, help="write the last episode's actions and qpos to this .npz")
    args = ap.parse_args(argv)
    for path in (args.export / "deploy.yaml", args.mjcf):
        if not path.is_file():
            print(f"error: {path}: no such file", file=sys.stderr)
            return 2
    deploy = yaml.safe_load((args.export / "deploy.yaml").read_text())
    try:
        model = build_model(args.mjcf, deploy)
        data = mujoco.MjData(model)
        ctrl = Controller(deploy, args.export, model)
        scenario = Scenario(deploy, model, ctrl, np.random.default_rng(args.seed), quiet=args.scenario == "quiet")
    except ClientError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    init = dict(np.load(args.init)) if args.init else None
    steps = args.steps or scenario.steps
    survived = 0
    for ep in range(args.episodes):
        n, ended, actions, qpos = run_episode(model, data, ctrl, scenario, steps, init)
        survived += ended == "time-out"
        print(f"episode {ep}: {'survived' if ended == 'time-out' else ended} after {n * scenario.dt:.2f} s")
        if args.record:
            np.savez(args.record, actions=actions, qpos=qpos, ended=ended)
    print(f"survival: {survived}/{args.episodes} episodes ({100.0 * survived / args.episodes:.1f} %), "
          f"{steps * scenario.dt:.1f} s each, scenario {args.scenario}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
