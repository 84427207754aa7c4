"""The batched G1 environment: N MuJoCo simulations on `mujoco.batch.Batch`, as one TorchRL `EnvBase`.

No Python loop over environments: actions, observations, rewards and resets are tensor operations over
the whole batch (or over the rows being reset). The task module supplies terms; this class owns the
simulation, the observation groups and their history, noise, domain randomization and episode bookkeeping.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping

import mujoco
import mujoco.batch
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from blinddex.envs import mdp
from blinddex.config import check_task_variant
from blinddex.envs.task import get_task
from blinddex.errors import ConfigError
from blinddex.robot import build_g1_spec, compile_robot

log = logging.getLogger(__name__)
_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)


@dataclass
class SimState:
    """float32 tensors of the current batch state, refreshed after every control step (and reset)."""

    base_pos: torch.Tensor  # (N, 3) world
    base_quat: torch.Tensor  # (N, 4) world, (w, x, y, z)
    base_lin_vel_w: torch.Tensor  # (N, 3) world
    base_lin_vel_b: torch.Tensor  # (N, 3) pelvis frame
    base_ang_vel_b: torch.Tensor  # (N, 3) pelvis frame = the pelvis IMU's gyro
    projected_gravity: torch.Tensor  # (N, 3) pelvis frame
    q: torch.Tensor  # (N, 29) joint positions
    qd: torch.Tensor  # (N, 29) joint velocities
    q_rel: torch.Tensor  # (N, 29) q - q_default
    qd_prev: torch.Tensor  # (N, 29) joint velocities one control step earlier
    torque: torch.Tensor  # (N, 29) actuator forces of the last physics substep
    action: torch.Tensor  # (N, 29) a_t, the action just applied
    prev_action: torch.Tensor  # (N, 29) a_{t-1}
    contact_force: dict[str, torch.Tensor]  # contact sensor name -> (N,) |net contact force| (last substep)
    contact_count: dict[str, torch.Tensor]  # contact sensor name -> (N,) number of matched contacts (last substep)
    body_pos: torch.Tensor  # (N, nbody, 3) world positions of the body frames (current)
    body_quat: torch.Tensor  # (N, nbody, 4) world orientations of the body frames (current)
    qpos: torch.Tensor  # (N, nq) the whole position state (objects' free joints included)
    qvel: torch.Tensor  # (N, nv)
    step: torch.Tensor  # (N,) control steps since the episode started
    dt: float  # control period (s)
    extras: dict[str, torch.Tensor] = field(default_factory=dict)  # task-owned state (commands, ...)


def _torch_view(array: np.ndarray) -> torch.Tensor:
    """Zero-copy torch view of a Batch array (read-only output arrays are only ever read)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
        return torch.from_numpy(array)


class BlindDexEnv(EnvBase):
    """N batched simulations of one task with one observation variant.

    Output keys: `policy` (the actor's input, history-stacked and flattened, with noise), `critic` (actor
    terms plus privileged state, no noise), `estimator_target`, `reward`, `done`, `terminated`, `truncated`.
    """

    batch_locked = True

    def __init__(
        self,
        task_cfg: Mapping[str, Any],
        robot_cfg: Mapping[str, Any],
        variant_cfg: Mapping[str, Any],
        num_envs: int,
        nthread: int = 0,
        seed: int = 0,
        device: str = "cpu",
        visual: bool = False,
        teacher_variant_cfg: Mapping[str, Any] | None = None,
    ):
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.num_envs = num_envs
        self.task_cfg, self.robot_cfg, self.variant_cfg = task_cfg, robot_cfg, variant_cfg
        task_cls = get_task(task_cfg["name"])
        check_task_variant(task_cls.name, variant_cfg["name"])
        spec = build_g1_spec(robot_cfg, visual=visual)
        task_cls.edit_spec(spec, task_cfg)
        self.model, self.robot = compile_robot(spec, robot_cfg)
        self.sim = mujoco.batch.Batch(self.model, num_envs, nthread)
        self.decimation = int(robot_cfg["decimation"])
        self.action_scale = float(robot_cfg["action_scale"])
        self.dt = self.decimation * float(self.model.opt.timestep)
        self.max_episode_steps = int(round(float(task_cfg["episode_s"]) / self.dt))
        self.generator = torch.Generator().manual_seed(seed)

        # live (N, ...) views of the batch state (float64) and of its outputs
        self._qpos = _torch_view(self.sim.bind("qpos"))
        self._qvel = _torch_view(self.sim.bind("qvel"))
        self._ctrl = _torch_view(self.sim.bind("ctrl"))
        self._sensordata = _torch_view(self.sim.bind("sensordata"))
        self._actuator_force = _torch_view(self.sim.bind("actuator_force"))
        self._xpos = _torch_view(self.sim.bind("xpos"))
        self._xquat = _torch_view(self.sim.bind("xquat"))
        r = self.robot
        self.q_default = torch.as_tensor(r.q_default, dtype=torch.float32)
        self._qpos_idx = torch.as_tensor(r.qpos_adr, dtype=torch.long)
        self._qvel_idx = torch.as_tensor(r.qvel_adr, dtype=torch.long)
        hinge_range = self.model.jnt_range[self._hinge_ids()]
        self.joint_lower = torch.as_tensor(hinge_range[:, 0], dtype=torch.float32)
        self.joint_upper = torch.as_tensor(hinge_range[:, 1], dtype=torch.float32)
        self._init_domain_randomization()

        n, nu = num_envs, r.nu
        self._action = torch.zeros(n, nu)
        self._prev_action = torch.zeros(n, nu)
        self._qd_prev = torch.zeros(n, nu)
        self._step_count = torch.zeros(n, dtype=torch.long)
        self._state: SimState | None = None
        self.sim_errors = 0  # simulations reset after MuJoCo raised (cumulative)

        self.task = task_cls(self, task_cfg)
        self.policy_terms = tuple(variant_cfg["policy_terms"])
        unknown = [t for t in self.policy_terms if t not in task_cls.obs_terms]
        if unknown:
            raise ConfigError(
                f"variant {variant_cfg['name']!r} asks for terms task {task_cls.name!r} does not provide: {unknown}; "
                f"available: {', '.join(task_cls.obs_terms)}"
            )
        self.critic_terms = self.policy_terms + tuple(t for t in task_cls.privileged_terms if t not in self.policy_terms)
        self.history = int(variant_cfg["history"])
        # DAgger: the teacher's input (`teacher_policy`), built from the teacher variant's terms and history
        self.teacher_terms: tuple[str, ...] = ()
        if teacher_variant_cfg is not None:
            if teacher_variant_cfg.get("se_feedback"):
                raise ConfigError("a DAgger teacher must not use state-estimate feedback (+SE)")
            self.teacher_terms = tuple(teacher_variant_cfg["policy_terms"])
            self.teacher_history = int(teacher_variant_cfg["history"])
            unknown = [t for t in self.teacher_terms if t not in task_cls.obs_terms]
            if unknown:
                raise ConfigError(f"the teacher's variant asks for terms task {task_cls.name!r} lacks: {unknown}")
        # +SE: the estimator's previous estimate z_hat(t-1) is appended to the actor's (and so the estimator's)
        # input. The policy passes its estimate with the action as `estimate`; a new episode starts from
        # `se_initial` (the trainer keeps it at the mean of the estimator's target statistics).
        self.se_feedback = bool(variant_cfg.get("se_feedback", False))
        self.noise = {k: float(v) for k, v in (task_cfg.get("noise") or {}).items()}
        self._episode = _EpisodeStats(n, task_cls.metric_names, tuple(task_cls.reward_terms))

        # first reset of every simulation, then the observation layout and specs
        self._reset_rows(torch.arange(n))
        frame = self._frame(self.policy_terms)
        self.policy_layout = _layout(frame, self.history)
        self.frame_dim = sum(v.shape[-1] for v in frame.values())
        self._noise_scale = torch.cat(
            [torch.full((v.shape[-1],), self.noise.get(k, 0.0)) for k, v in frame.items()]
        )
        self._hist = torch.zeros(n, self.history, self.frame_dim)
        self._hist[:] = self._noisy(torch.cat(list(frame.values()), -1))[:, None]
        if self.teacher_terms:
            tframe = self._frame(self.teacher_terms)
            self.teacher_layout = _layout(tframe, self.teacher_history)
            self._teacher_noise_scale = torch.cat(
                [torch.full((v.shape[-1],), self.noise.get(k, 0.0)) for k, v in tframe.items()])
            tdim = self._teacher_noise_scale.shape[0]
            self._thist = torch.zeros(n, self.teacher_history, tdim)
            self._thist[:] = self._noisy(torch.cat(list(tframe.values()), -1), self._teacher_noise_scale)[:, None]
        self.se_dim = sum(v.shape[-1] for v in self._frame(self.task.estimator_target_terms).values())
        self.se_initial = torch.zeros(self.se_dim)
        self._se_prev = torch.zeros(n, self.se_dim if self.se_feedback else 0)
        if self.se_feedback:
            start = self.history * self.frame_dim
            self.policy_layout["se_estimate"] = slice(start, start + self.se_dim)
        self._make_specs()

    # ------------------------------------------------------------------ construction helpers
    def _hinge_ids(self) -> np.ndarray:
        return np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.robot.joint_names])

    def _init_domain_randomization(self) -> None:
        dr = self.task_cfg.get("domain_randomization") or {}
        self._dr = dr
        self._nominal_mass = torch.as_tensor(self.model.body_mass.copy())
        self._nominal_gain = torch.as_tensor(self.model.actuator_gainprm[:, 0].copy())
        self._nominal_bias = torch.as_tensor(self.model.actuator_biasprm[:, :3].copy())
        self._body_mass = self.expanded("body_mass") if dr.get("mass_scale") else None
        self._geom_friction = self.expanded("geom_friction") if dr.get("friction") else None
        if dr.get("motor_strength"):
            self._gain = self.expanded("actuator_gainprm")
            self._bias = self.expanded("actuator_biasprm")
        else:
            self._gain = self._bias = None

    def expanded(self, field: str) -> torch.Tensor:
        """Live (N, ...) per-simulation view of a model field, made per-simulation on first use (shared by the
        environment's and the task's randomization)."""
        views = self.__dict__.setdefault("_expanded", {})
        if field not in views:
            views[field] = _torch_view(self.sim.expand(field))
        return views[field]

    def _uniform(self, shape: tuple[int, ...], low: float, high: float) -> torch.Tensor:
        return low + (high - low) * torch.rand(shape, generator=self.generator, dtype=torch.float64)

    def _randomize(self, ids: torch.Tensor) -> None:
        """Resample per-simulation physics (link masses, friction, motor strength) for rows `ids`."""
        k = len(ids)
        if self._body_mass is not None:
            lo, hi = self._dr["mass_scale"]
            scale = self._uniform((k, self.model.nbody), lo, hi)
            self._body_mass[ids] = self._nominal_mass * scale
        if self._geom_friction is not None:
            lo, hi = self._dr["friction"]  # one coefficient per env for every geom (MuJoCo combines by max)
            self._geom_friction[ids, :, 0] = self._uniform((k, 1), lo, hi)
        if self._gain is not None:
            lo, hi = self._dr["motor_strength"]
            s = self._uniform((k, self.model.nu), lo, hi)
            self._gain[ids, :, 0] = self._nominal_gain * s
            self._bias[ids, :, 1:3] = self._nominal_bias[:, 1:3] * s[..., None]
        if hasattr(self, "task"):
            self.task.randomize(ids)  # task-owned physics (object mass, friction, restitution)
        if self._body_mass is not None or getattr(getattr(self, "task", None), "changes_mass", False):
            self.sim.set_const(ids.numpy())

    def _make_specs(self) -> None:
        n = self.num_envs
        crit = self._frame(self.critic_terms)
        est = self._frame(self.task.estimator_target_terms)
        self.critic_layout = _layout(crit, 1)
        self.estimator_target_layout = _layout(est, 1)
        units = self.task.estimator_units
        # estimator error groups: metric name -> (slice of the target, scale to the reported unit)
        self.estimator_error_groups = {units.get(k, (k, 1.0))[0]: (sl, float(units.get(k, (k, 1.0))[1]))
                                       for k, sl in self.estimator_target_layout.items()}
        self.observation_spec = Composite(
            policy=Unbounded(shape=(n, self.history * self.frame_dim + self._se_prev.shape[-1])),
            critic=Unbounded(shape=(n, sum(v.shape[-1] for v in crit.values()))),
            estimator_target=Unbounded(shape=(n, sum(v.shape[-1] for v in est.values()))),
            shape=(n,),
        )
        if self.teacher_terms:
            self.observation_spec["teacher_policy"] = Unbounded(shape=(n, self._thist.shape[1] * self._thist.shape[2]))
        self.action_spec = Unbounded(shape=(n, self.robot.nu))
        self.reward_spec = Unbounded(shape=(n, 1))
        self.done_spec = Composite(
            done=Categorical(2, shape=(n, 1), dtype=torch.bool),
            terminated=Categorical(2, shape=(n, 1), dtype=torch.bool),
            truncated=Categorical(2, shape=(n, 1), dtype=torch.bool),
            shape=(n,),
        )

    # ------------------------------------------------------------------ state and observations
    def state(self) -> SimState:
        """The current batch state as float32 tensors (computed on demand, cached until the next step)."""
        if self._state is None:
            self._state = self._read_state()
            self._term_cache: dict[str, torch.Tensor] = {}
        return self._state

    def _read_state(self) -> SimState:
        r = self.robot
        qpos, qvel = self._qpos.float(), self._qvel.float()
        b, v = r.base_qpos_adr, r.base_qvel_adr
        quat = qpos[:, b + 3 : b + 7]
        quat = quat / quat.norm(dim=-1, keepdim=True)
        lin_w = qvel[:, v : v + 3]
        q = qpos[:, self._qpos_idx]
        sd = self._sensordata
        contacts = {name[len("contact_"):]: adr for name, (adr, dim) in r.sensor_adr.items()
                    if name.startswith("contact_")}
        return SimState(
            base_pos=qpos[:, b : b + 3],
            base_quat=quat,
            base_lin_vel_w=lin_w,
            base_lin_vel_b=mdp.quat_rotate_inverse(quat, lin_w),
            base_ang_vel_b=qvel[:, v + 3 : v + 6],  # free-joint angular velocity is in the body frame
            projected_gravity=mdp.projected_gravity(quat),
            q=q,
            qd=qvel[:, self._qvel_idx],
            q_rel=q - self.q_default,
            qd_prev=self._qd_prev,
            torque=self._actuator_force.float(),
            action=self._action,
            prev_action=self._prev_action,
            contact_force={k: sd[:, a + 1 : a + 4].float().norm(dim=-1) for k, a in contacts.items()},
            contact_count={k: sd[:, a] for k, a in contacts.items()},
            body_pos=self._xpos.float(),
            body_quat=self._xquat.float(),
            qpos=qpos,
            qvel=qvel,
            step=self._step_count,
            dt=self.dt,
            extras=self.task.extras if hasattr(self, "task") else {},
        )

    def _frame(self, terms: tuple[str, ...]) -> dict[str, torch.Tensor]:
        """Observation terms of the current state, each computed once per state (cached with it)."""
        s = self.state()
        cache = self._term_cache
        for t in terms:
            if t not in cache:
                cache[t] = self.task.obs_terms[t](s)
        return {t: cache[t] for t in terms}

    def _noisy(self, frame: torch.Tensor, scale: torch.Tensor | None = None) -> torch.Tensor:
        """Add the task's uniform observation noise (per term, half-width in the term's units) to a frame."""
        if not any(self.noise.values()):
            return frame
        u = 2.0 * torch.rand(frame.shape, generator=self.generator) - 1.0
        return frame + u * (self._noise_scale if scale is None else scale)

    def _observations(self) -> dict[str, torch.Tensor]:
        crit = torch.cat(list(self._frame(self.critic_terms).values()), -1)
        est = torch.cat(list(self._frame(self.task.estimator_target_terms).values()), -1)
        policy = torch.cat([self._hist.reshape(self.num_envs, -1), self._se_prev], dim=-1)
        out = {"policy": policy, "critic": crit, "estimator_target": est}
        if self.teacher_terms:
            out["teacher_policy"] = self._thist.reshape(self.num_envs, -1)
        return out

    def _push_history(self, rows: torch.Tensor | None = None) -> None:
        frame = self._noisy(torch.cat(list(self._frame(self.policy_terms).values()), -1))
        self._hist = _pushed(self._hist, frame, rows)
        if self.teacher_terms:
            tframe = self._noisy(torch.cat(list(self._frame(self.teacher_terms).values()), -1),
                                 self._teacher_noise_scale)
            self._thist = _pushed(self._thist, tframe, rows)

    # ------------------------------------------------------------------ TorchRL interface
    def _reset_rows(self, ids: torch.Tensor) -> None:
        ids_np = ids.numpy()
        self.sim.reset(ids_np, self.robot.keyframe, stage=int(mujoco.mjtStage.mjSTAGE_NONE))
        self._randomize(ids)
        self._action[ids] = 0.0
        self._prev_action[ids] = 0.0
        self._step_count[ids] = 0
        self._state = None
        if hasattr(self, "task"):
            self.task.reset(ids)
        self._ctrl[ids] = self.q_default.double()
        self.sim.forward(ids_np)
        if hasattr(self, "task"):
            self.task.after_reset(ids)
        self._qd_prev[ids] = self._qvel[ids][:, self._qvel_idx].float()
        self._state = None

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is not None and "_reset" in tensordict.keys():
            ids = tensordict["_reset"].reshape(-1).nonzero().squeeze(-1)
        else:
            ids = torch.arange(self.num_envs)
        if len(ids):
            self._reset_rows(ids)
            self._push_history(ids)
            if self.se_feedback:
                self._se_prev[ids] = self.se_initial
        out = self._observations()
        false = torch.zeros(self.num_envs, 1, dtype=torch.bool)
        return TensorDict({**out, "done": false, "terminated": false.clone(), "truncated": false.clone()},
                          batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"].to(torch.float32)
        if self.se_feedback:
            estimate = tensordict.get("estimate", None)
            if estimate is None:
                raise KeyError("a +SE variant needs the policy to pass its state estimate as 'estimate'")
            self._se_prev = estimate.detach().to(torch.float32).clone()
        self._prev_action = self._action
        self._action = action.clone()
        self._qd_prev = self.state().qd.clone()
        self.task.pre_physics(action)
        self._ctrl.copy_((self.q_default + self.action_scale * action).double())
        failed = torch.zeros(self.num_envs, dtype=torch.bool)
        try:
            # mjSTAGE_VEL: body poses are computed at the new state (free: the next step starts from them)
            self.sim.step(None, nstep=self.decimation, stage=_STAGE_VEL)
        except mujoco.batch.SimulationError as err:  # those sims kept their state; reset them below
            failed[torch.as_tensor(np.asarray(err.ids), dtype=torch.long)] = True
            self.sim_errors += int(failed.sum())
            log.warning("MuJoCo failed in %d simulations (reset): %s", int(failed.sum()), err)
        self._step_count += 1
        self._state = None
        s = self.state()
        self.task.post_physics(s)
        terminated = self.task.terminations(s) & ~failed
        s.extras["terminated"] = terminated  # reward terms may read this step's terminations
        reward, parts = self._reward(s)
        truncated = (self._step_count >= self.max_episode_steps) | failed
        self._push_history()
        out = self._observations()
        done = terminated | truncated
        self._episode.update(reward, parts, self.task.step_metrics(s), terminated, done, failed,
                             self.task.episode_metrics(done.nonzero().squeeze(-1)) if done.any() else {})
        return TensorDict(
            {**out, "reward": reward[:, None], "done": done[:, None], "terminated": terminated[:, None],
             "truncated": truncated[:, None]},
            batch_size=self.batch_size,
        )

    def _reward(self, s: SimState) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Sum of weighted reward terms, times the control period (so weights are per second)."""
        parts = {}
        total = torch.zeros(self.num_envs)
        for name, fn, weight, params in self._reward_spec():
            value = weight * fn(s, **params) * self.dt
            parts[name] = value
            total = total + value
        return total, parts

    def _reward_spec(self) -> list[tuple[str, Any, float, dict[str, Any]]]:
        """(name, term, weight, params) of every reward term with a non-zero weight, parsed once."""
        if getattr(self, "_rewards", None) is None:
            self._rewards = []
            for name, fn in self.task.reward_terms.items():
                params = dict(self.task_cfg["rewards"][name])
                weight = float(params.pop("weight"))
                if weight != 0.0:
                    self._rewards.append((name, fn, weight, params))
        return self._rewards

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.generator.manual_seed(int(seed))

    # ------------------------------------------------------------------ logging
    def pop_episode_stats(self) -> dict[str, Any]:
        """Statistics of the episodes finished since the last call (see `_EpisodeStats.pop`)."""
        return self._episode.pop()


def _pushed(hist: torch.Tensor, frame: torch.Tensor, rows: torch.Tensor | None) -> torch.Tensor:
    """History (N, K, d) with `frame` appended (oldest dropped); for reset `rows`, filled with their frame."""
    if rows is None:
        return torch.cat([hist[:, 1:], frame[:, None]], dim=1)
    hist[rows] = frame[rows, None].expand(-1, hist.shape[1], -1)  # a new episode: every entry is its first frame
    return hist


def _layout(frame: dict[str, torch.Tensor], history: int) -> dict[str, slice]:
    """Slices of each term in the newest frame of a flattened (history * frame_dim) vector."""
    dim = sum(v.shape[-1] for v in frame.values())
    out, start = {}, (history - 1) * dim
    for name, value in frame.items():
        out[name] = slice(start, start + value.shape[-1])
        start += value.shape[-1]
    return out


class _EpisodeStats:
    """Per-env running sums of reward, reward terms and step metrics; finished episodes are collected."""

    def __init__(self, n: int, metric_names: tuple[str, ...], reward_names: tuple[str, ...]):
        self.n = n
        self.ret = torch.zeros(n)
        self.length = torch.zeros(n)
        self.metric_sum = {k: torch.zeros(n) for k in metric_names}
        self.term_sum = {k: torch.zeros(n) for k in reward_names}
        self._finished: list[dict[str, torch.Tensor]] = []
        self.sim_failures = 0

    def update(self, reward, parts, metrics, terminated, done, failed, at_end=None) -> None:
        """One control step. `metrics` are per-step (averaged over the episode); `at_end` holds
        per-episode values of the rows finishing now (done.nonzero() order), taken as they are."""
        self.ret += reward
        self.length += 1
        for k, v in metrics.items():
            self.metric_sum[k] += v
        for k, v in parts.items():
            self.term_sum[k] += v
        self.sim_failures += int(failed.sum())
        if done.any():
            rows = done.nonzero().squeeze(-1)
            ep = {
                "return": self.ret[rows].clone(),
                "length": self.length[rows].clone(),
                "survived": (~terminated[rows]).float(),
                **{k: (v[rows] / self.length[rows]).clone() for k, v in self.metric_sum.items()},
                **{f"reward/{k}": v[rows].clone() for k, v in self.term_sum.items()},
                **(at_end or {}),
            }
            self._finished.append(ep)
            self.ret[rows] = 0.0
            self.length[rows] = 0.0
            for v in (*self.metric_sum.values(), *self.term_sum.values()):
                v[rows] = 0.0

    def pop(self) -> dict[str, Any]:
        """{key: (episodes,) tensor} over the episodes finished since the last call, plus `sim_failures`."""
        if self._finished:
            out = {k: torch.cat([e[k] for e in self._finished]) for k in self._finished[0]}
        else:
            out = {}
        out["sim_failures"] = self.sim_failures
        self._finished, self.sim_failures = [], 0
        return out
