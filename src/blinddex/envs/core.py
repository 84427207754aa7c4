"""The batched G1 environment: N MuJoCo simulations (`mujoco.batch` or MuJoCo Warp), as one TorchRL `EnvBase`.

No Python loop over environments: actions, observations, rewards and resets are tensor operations over
the whole batch (or over the rows being reset). The task class (passed in by `blinddex.envs.make_env`) supplies
term tables; this class owns the simulation, the observation groups (`groups.ObsGroup`), the terminations and
the step; one module each holds what it delegates: domain randomization (`randomization`), the interval
events and ramps (`events`), the term tables (`terms`), the episode statistics (`episodes`). Tasks write
simulation state only through the small state API below (`root`, `free_joint`, `set_joint_positions`,
`body_positions`, `step_count`).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any, Mapping

import mujoco
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from blinddex.envs import math_utils as mu
from blinddex.envs.backends import make_backend
from blinddex.envs.episodes import EpisodeStats
from blinddex.envs.events import IntervalEvent, parse_ramp, ramp_scale
from blinddex.envs.free_joint import FreeJoint
from blinddex.envs.groups import ObsBuffer, ObsGroup
from blinddex.envs.randomization import DomainRandomization
from blinddex.envs.soft_terminations import SoftTerminations
from blinddex.envs.state import SimState
from blinddex.envs.terms import term_table
from blinddex.errors import ConfigError
from blinddex.robot import build_g1_spec, compile_robot

if TYPE_CHECKING:
    from blinddex.envs.task import Task

log = logging.getLogger(__name__)


class BlindDexEnv(EnvBase):
    """N batched simulations of one task with one observation variant.

    Output keys: `policy` (the actor's input), `critic` (the actor's terms and history without noise, plus
    privileged state), `estimator_target`, `teacher_policy` (DAgger, kickstarting), `reward`, `done`, `terminated`,
    `truncated` (see `blinddex.envs.groups`).
    """

    batch_locked = True

    def __init__(
        self,
        task_cls: type[Task],
        task_cfg: Mapping[str, Any],
        robot_cfg: Mapping[str, Any],
        variant_cfg: Mapping[str, Any],
        num_envs: int,
        nthread: int = 0,
        seed: int = 0,
        device: str = "cpu",
        visual: bool = False,
        teacher_variant_cfg: Mapping[str, Any] | None = None,
        backend: str = "batch",
        warp_cfg: Mapping[str, Any] | None = None,
    ):
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.num_envs = num_envs
        self.task_cfg, self.robot_cfg, self.variant_cfg = task_cfg, robot_cfg, variant_cfg
        spec = build_g1_spec(robot_cfg, visual=visual)
        task_cls.edit_spec(spec, task_cfg)
        self.model, self.robot = compile_robot(spec, robot_cfg)
        # the physics (`blinddex.envs.backends`): mujoco.batch (C, float64) or MuJoCo Warp (float32)
        self.sim = make_backend(backend, self.model, num_envs, nthread, warp_cfg)
        self.backend = self.sim.name
        self.decimation = int(robot_cfg["decimation"])
        self.action_scale = float(robot_cfg["action_scale"])
        self.max_qvel = float(robot_cfg.get("max_qvel", 1000.0))
        self.dt = self.decimation * float(self.model.opt.timestep)
        self.max_episode_steps = int(round(float(task_cfg["episode_s"]) / self.dt))
        # training may run episodes of another length (task.train_episode_s; null: episode_s): the time-out
        # switches to it once a training iteration is set (`set_training_iteration`); evaluation never sets one
        self._episode_steps = {False: self.max_episode_steps,
                               True: self._train_episode_steps(task_cfg.get("train_episode_s"))}
        self.generator = torch.Generator().manual_seed(seed)

        # live (N, ...) float64 views of the simulation state and of its outputs
        self._qpos, self._qvel = self.sim.view("qpos"), self.sim.view("qvel")
        self._ctrl = self.sim.view("ctrl")
        self._sensordata = self.sim.view("sensordata")
        self._actuator_force = self.sim.view("actuator_force")
        self._xpos = self.sim.view("xpos")
        self._xquat = self.sim.view("xquat")
        r = self.robot
        self.root = FreeJoint(self._qpos, self._qvel, r.base_qpos_adr, r.base_qvel_adr)
        self.q_default = torch.as_tensor(r.q_default, dtype=torch.float32)
        self._qpos_idx = torch.as_tensor(r.qpos_adr, dtype=torch.long)
        self._qvel_idx = torch.as_tensor(r.qvel_adr, dtype=torch.long)
        hinge_range = self.model.jnt_range[self._hinge_ids()]
        self.joint_lower = torch.as_tensor(hinge_range[:, 0], dtype=torch.float32)
        self.joint_upper = torch.as_tensor(hinge_range[:, 1], dtype=torch.float32)
        # the robot's randomized physics (the task's own is drawn by the task)
        self.dr = DomainRandomization(task_cfg.get("domain_randomization"), self.model, num_envs, self.expanded,
                                      self.generator)

        n, nu = num_envs, r.nu
        # +VS (variable stiffness): the action is [position targets (nu), gain logits (nu)]; each control step
        # scales every actuator's whole PD force by alpha = sigmoid(logit) (paper: tau = alpha [Kp (q_des - q)
        # - Kd qd]), on top of the motor-strength randomization, through per-simulation actuator parameters
        self.variable_stiffness = bool(variant_cfg.get("variable_stiffness", False))
        self.action_dim = 2 * nu if self.variable_stiffness else nu
        if self.variable_stiffness:
            self.dr.use_gains()
        self._action = torch.zeros(n, self.action_dim)
        self._prev_action = torch.zeros(n, self.action_dim)
        self._qd_prev = torch.zeros(n, nu)
        self._step_count = torch.zeros(n, dtype=torch.long)
        # the step at which each env's current episode times out: max_episode_steps, except for the first episodes
        # after `stagger_episode_ends` (a resumed run), cut short at random so that the time-outs do not come at once
        self._step_limit = torch.full((n,), self.max_episode_steps, dtype=torch.long)
        self._stagger_pending = False
        self._state: SimState | None = None
        self.sim_errors = 0  # failed (diverged) simulations, reset (cumulative; see _step_physics)

        self.task = task_cls(self, task_cfg)
        name = task_cls.name
        self._rewards = [(k, fn, float(e.pop("weight")), e)
                         for k, fn, e in term_table("rewards", task_cls.reward_terms, task_cfg.get("rewards"), name)]
        self._rewards = [r for r in self._rewards if r[2] != 0.0]
        # training-only shaping (`rewards.<name>.fade_iterations: [start, full]`): the full weight before `start`,
        # falling linearly to 0 at `full`, and 0 outside training (evaluation, rendering)
        self._reward_fades = {k: parse_ramp(e.pop("fade_iterations"), f"task.rewards.{k}.fade_iterations")
                              for k, _, _, e in self._rewards if "fade_iterations" in e}
        self._reward_fades = {k: v for k, v in self._reward_fades.items() if v is not None}
        self._reward_scale = {k: 0.0 for k in self._reward_fades}
        self._terminations = term_table("terminations", task_cls.termination_terms, task_cfg.get("terminations"), name)
        self._events = [IntervalEvent(k, fn, e.pop("interval_s"), e, n, self.dt)
                        for k, fn, e in term_table("events", task_cls.event_terms, task_cfg.get("events"), name)]
        self._last_parts: dict[str, torch.Tensor] = {}
        # terminations softened during training (curriculum.soft_terminations): penalties, ramped thresholds
        self.soft = SoftTerminations(task_cfg.get("soft_terminations"), self._terminations, name)
        self._soft_hits: dict[str, torch.Tensor] = {}
        self.noise = {k: float(v) for k, v in (task_cfg.get("noise") or {}).items()}
        self._episode = EpisodeStats(n, task_cls.metric_names, tuple(task_cls.reward_terms) + self.soft.reward_names)

        # +SE: the estimator's previous estimate z_hat(t-1) is appended to the actor's (and so the estimator's)
        # input and to the critic's. The policy passes its estimate with the action as `estimate`; a new episode
        # starts from `se_initial` (the trainer keeps it at the mean of the estimator's target statistics).
        self.se_feedback = bool(variant_cfg.get("se_feedback", False))
        self.groups = self._describe_groups(task_cls, variant_cfg, teacher_variant_cfg)

        # first reset of every simulation, then the observation buffers and specs
        self._reset_rows(torch.arange(n))
        self.se_dim = sum(v.shape[-1] for v in self._frame(self.task.estimator_target_terms).values())
        self.se_initial = torch.zeros(self.se_dim)
        self._se_prev = torch.zeros(n, self.se_dim)
        self.buffers = {k: ObsBuffer(g, self._frame, self.noise, self.se_dim, n) for k, g in self.groups.items()}
        for buf in self.buffers.values():  # policy first, then teacher_policy: the order of the noise draws
            buf.fill(self.generator)
        self._make_specs()

    # ------------------------------------------------------------------ construction helpers
    def _describe_groups(self, task_cls, variant_cfg, teacher_cfg) -> dict[str, ObsGroup]:
        """The observation groups of this task and variant (see `blinddex.envs.groups`)."""

        def terms_of(cfg, who: str) -> tuple[str, ...]:
            terms = tuple(cfg["policy_terms"])
            unknown = [t for t in terms if t not in task_cls.obs_terms]
            if unknown:
                raise ConfigError(f"{who} asks for terms task {task_cls.name!r} does not provide: {unknown}; "
                                  f"available: {', '.join(task_cls.obs_terms)}")
            return terms

        policy_terms = terms_of(variant_cfg, f"variant {variant_cfg['name']!r}")
        k = int(variant_cfg["history"])
        groups = {
            "policy": ObsGroup(policy_terms, k, noise=True, append_estimate=self.se_feedback),
            "critic": ObsGroup(policy_terms, k, current_terms=tuple(t for t in task_cls.privileged_terms
                                                                    if t not in policy_terms),
                               append_estimate=self.se_feedback),
            "estimator_target": ObsGroup(tuple(task_cls.estimator_target_terms)),
        }
        if teacher_cfg is not None:  # DAgger, kickstarting: the teacher's actor input, as its own variant builds it
            if teacher_cfg.get("se_feedback"):
                raise ConfigError("a teacher must not use state-estimate feedback (+SE)")
            groups["teacher_policy"] = ObsGroup(terms_of(teacher_cfg, "the teacher's variant"),
                                                int(teacher_cfg["history"]), noise=True)
        return groups

    def _train_episode_steps(self, train_episode_s) -> int:
        """Control steps of a training episode: `task.train_episode_s` (null: episode_s); > 0 s or an error."""
        if train_episode_s is None:
            return self.max_episode_steps
        steps = int(round(float(train_episode_s) / self.dt))
        if steps < 1:
            raise ConfigError(f"task.train_episode_s={train_episode_s} is not allowed: a training episode needs at "
                              f"least one control step ({self.dt:g} s); null = task.episode_s")
        return steps

    def _hinge_ids(self) -> np.ndarray:
        return np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.robot.joint_names])

    def expanded(self, field: str) -> torch.Tensor:
        """Live (N, ...) per-simulation view of a model field, made per-simulation on first use (shared by the
        environment's and the task's randomization)."""
        views = self.__dict__.setdefault("_expanded", {})
        if field not in views:
            views[field] = self.sim.expand(field)
        return views[field]

    def _randomize(self, ids: torch.Tensor) -> None:
        """Resample per-simulation physics for rows `ids`: the robot's (`self.dr`), then the task's (an object's
        mass, friction, restitution)."""
        self.dr.sample(ids)
        self.task.randomize(ids)
        if self.dr.changes_mass or self.task.changes_mass:
            self.sim.set_const(ids.numpy())

    def _make_specs(self) -> None:
        n = self.num_envs
        self.policy_layout = self.buffers["policy"].layout
        self.critic_layout = self.buffers["critic"].layout
        self.estimator_target_layout = self.buffers["estimator_target"].layout
        self.teacher_layout = self.buffers["teacher_policy"].layout if "teacher_policy" in self.buffers else {}
        units = self.task.estimator_units
        # estimator error groups: metric name -> (slice of the target, scale to the reported unit)
        self.estimator_error_groups = {units.get(k, (k, 1.0))[0]: (sl, float(units.get(k, (k, 1.0))[1]))
                                       for k, sl in self.estimator_target_layout.items()}
        self.observation_spec = Composite(
            {k: Unbounded(shape=(n, b.dim)) for k, b in self.buffers.items()}, shape=(n,))
        self.action_spec = Unbounded(shape=(n, self.action_dim))
        self.reward_spec = Unbounded(shape=(n, 1))
        self.done_spec = Composite(
            done=Categorical(2, shape=(n, 1), dtype=torch.bool),
            terminated=Categorical(2, shape=(n, 1), dtype=torch.bool),
            truncated=Categorical(2, shape=(n, 1), dtype=torch.bool),
            shape=(n,),
        )

    # ------------------------------------------------------------------ the state API tasks use
    def free_joint(self, name: str) -> FreeJoint:
        """Access to the rows of the free joint called `name` (an object's)."""
        j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0 or self.model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"the model has no free joint called {name!r}")
        return FreeJoint(self._qpos, self._qvel, int(self.model.jnt_qposadr[j]), int(self.model.jnt_dofadr[j]))

    def mocap_positions(self) -> torch.Tensor:
        """Live (N, nmocap, 3) positions of the mocap bodies (a task's static props: a table)."""
        return self.sim.view("mocap_pos")

    def reset_passive_joints(self, ids: torch.Tensor, names: tuple[str, ...]) -> None:
        """Zero the position and velocity of the named 1-dof joints (an object's hinges) in rows `ids`."""
        for name in names:
            j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0 or int(self.model.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE),
                                                            int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ValueError(f"the model has no hinge or slide joint called {name!r}")
            self._qpos[ids, int(self.model.jnt_qposadr[j])] = 0.0
            self._qvel[ids, int(self.model.jnt_dofadr[j])] = 0.0

    def set_joint_positions(self, ids: torch.Tensor, q: torch.Tensor) -> None:
        """Joint positions (k, 29), in actuator order, of rows `ids`."""
        self._qpos[ids[:, None], self._qpos_idx[None, :]] = q.double()

    def joint_positions(self, ids: torch.Tensor) -> torch.Tensor:
        """Joint positions (k, 29) of rows `ids`, in actuator order (float32)."""
        return self._qpos[ids[:, None], self._qpos_idx[None, :]].float()

    def qpos_rows(self, ids: torch.Tensor) -> torch.Tensor:
        """The whole qpos (k, nq) of rows `ids` (float32): an object's free joint included."""
        return self._qpos[ids].float()

    def body_positions(self, ids: torch.Tensor) -> torch.Tensor:
        """World positions (k, nbody, 3) of the body frames of rows `ids`, as last computed (float32)."""
        return self._xpos[ids].float()

    def body_quats(self, ids: torch.Tensor) -> torch.Tensor:
        """World orientations (k, nbody, 4), wxyz, of the body frames of rows `ids`, as last computed (float32)."""
        return self._xquat[ids].float()

    def stagger_episode_ends(self) -> None:
        """Spread the next episodes' time-outs over one episode length (a resumed training run calls this).

        Every env starts its episode at the same step after a reset of all of them. A fresh policy falls soon and
        at varied times, which scatters the episodes' phases; a good policy resumed from a checkpoint survives, and
        its envs would time out together, every episode length, for hundreds of iterations: bursts of finished
        episodes that bias rolling statistics and correlate the batches. At the next reset, each env's first
        episode is given a time-out drawn uniformly from 1..max_episode_steps (a truncation, bootstrapped as
        always); those first, cut episodes are left out of the episode statistics (`pop_episode_stats`). For the
        first episode length after that reset the statistics can hold only falls (no full episode can time out yet);
        from then on they are unbiased. Evaluation never staggers."""
        self._stagger_pending = True

    @property
    def cut_episodes(self) -> int:
        """How many envs' current episodes are cut short by `stagger_episode_ends` (left out of the statistics)."""
        return int(self._episode.cut.sum())

    @property
    def step_count(self) -> torch.Tensor:
        """(N,) control steps since each episode started (read-only)."""
        return self._step_count.clone()

    @property
    def ended_by(self) -> dict[str, torch.Tensor]:
        """The last step's terminations, by name: (N,) bool each, `diverged` included; a termination softened to
        a penalty (`curriculum.soft_terminations`) reads False while it ends nothing (read-only copies)."""
        return {k: v.clone() for k, v in self._last_parts.items()}

    def refresh(self, forward: bool = True) -> None:
        """After writing state from outside a step (tests, edits): recompute derived quantities (body poses,
        sensors) with mj_forward and drop the cached `state()`."""
        if forward:
            self.sim.forward()
        self._state = None

    def newest_frame(self, group: str) -> torch.Tensor:
        """The noise-free newest frame of observation group `group` at the current state: its stacked terms,
        then its current terms, (N, d)."""
        g = self.groups[group]
        return torch.cat(list(self._frame(g.terms + g.current_terms).values()), -1)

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
            base_lin_vel_b=mu.quat_rotate_inverse(quat, lin_w),
            base_ang_vel_b=qvel[:, v + 3 : v + 6],  # free-joint angular velocity is in the body frame
            projected_gravity=mu.projected_gravity(quat),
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
            extras=self.task.extras,
            task_state=self.task.state,
        )

    def _frame(self, terms: tuple[str, ...]) -> dict[str, torch.Tensor]:
        """Observation terms of the current state, each computed once per state (cached with it)."""
        s = self.state()
        cache = self._term_cache
        for t in terms:
            if t not in cache:
                cache[t] = self.task.obs_terms[t](s)
        return {t: cache[t] for t in terms}

    def _observations(self) -> dict[str, torch.Tensor]:
        return {k: b.value(self._se_prev) for k, b in self.buffers.items()}

    def _push_history(self, rows: torch.Tensor | None = None) -> None:
        for buf in self.buffers.values():
            buf.push(self.generator, rows)

    # ------------------------------------------------------------------ TorchRL interface
    def _reset_rows(self, ids: torch.Tensor) -> None:
        ids_np = ids.numpy()
        self.sim.reset(ids_np, self.robot.keyframe)
        self._randomize(ids)
        self._action[ids] = 0.0
        self._prev_action[ids] = 0.0
        self._step_count[ids] = 0
        self._step_limit[ids] = self.max_episode_steps
        self._state = None
        self.task.reset(ids)
        for event in self._events:
            event.arm(ids, self.generator)
        self._ctrl[ids] = self.q_default.double()
        held = self.task.held_pose(ids)
        if held is not None:  # rows starting in a pose (a reverse curriculum): their targets hold it
            rows, q = held
            self._ctrl[rows] = q.double()
            a = (q - self.q_default) / self.action_scale
            self._action[rows, : self.robot.nu] = a
            self._prev_action[rows, : self.robot.nu] = a
        self.sim.forward(ids_np)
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
            if self._stagger_pending:
                self._step_limit[ids] = torch.randint(1, self.max_episode_steps + 1, (len(ids),),
                                                      generator=self.generator)
                self._episode.cut[ids] = True
                self._stagger_pending = False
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
        self.begin_step(action)
        nu = self.robot.nu
        if self.variable_stiffness:
            self.dr.set_stiffness(torch.sigmoid(action[:, nu:]))
        self._ctrl.copy_((self.q_default + self.action_scale * action[:, :nu]).double())
        return self.finish_step(self._step_physics())

    def begin_step(self, action: torch.Tensor) -> None:
        """The part of a control step before the physics: the action recorded, the interval events (pushes,
        command changes) applied to the state, the task's pre-physics hook. (`blinddex.play` calls this and
        `finish_step` around physics it runs itself.)"""
        self._prev_action = self._action
        self._action = action.clone()
        self._qd_prev = self.state().qd.clone()
        for event in self._events:
            event.tick(self)
        self.task.pre_physics(action)

    def finish_step(self, failed: torch.Tensor) -> TensorDictBase:
        """The part of a control step after the physics (whose end state the batch holds): failed rows reset,
        task state, terminations, rewards, observations, episode statistics; returns the step's output."""
        if failed.any():  # a fresh start for those rows: their outputs below are finite and never bootstrapped
            self._reset_rows(failed.nonzero().squeeze(-1))
        self._step_count += 1
        self._state = None
        s = self.state()
        self.task.post_physics(s)
        terminated = self._terminated(s, failed)
        s.extras["terminated"] = terminated  # reward terms may read this step's terminations
        reward, parts = self._reward(s)
        if failed.any():  # a diverged simulation earns nothing for the step it diverged in
            reward = reward.masked_fill(failed, 0.0)
            parts = {k: v.masked_fill(failed, 0.0) for k, v in parts.items()}
        truncated = (self._step_count >= self._step_limit) & ~failed
        self._push_history()
        out = self._observations()
        done = terminated | truncated
        at_end = {}
        if done.any():
            rows = done.nonzero().squeeze(-1)
            at_end = {**self.task.episode_metrics(rows),
                      **{f"ended_by/{k}": v[rows].float() for k, v in self._last_parts.items()}}
            for key in self.task.success_metrics:  # a diverged episode is never a success
                at_end[key] = at_end[key].masked_fill(failed[rows], 0.0)
        self._episode.update(reward, parts, self.task.step_metrics(s), terminated, done, failed, at_end)
        return TensorDict(
            {**out, "reward": reward[:, None], "done": done[:, None], "terminated": terminated[:, None],
             "truncated": truncated[:, None]},
            batch_size=self.batch_size,
        )

    def termination_parts(self, s: SimState) -> dict[str, torch.Tensor]:
        """Each termination term's (N,) bool at state `s`, by name (a threshold ramped by
        `curriculum.soft_terminations` at its current value)."""
        return {name: fn(s, **self.soft.params(name, params)) for name, fn, params in self._terminations}

    def _terminated(self, s: SimState, failed: torch.Tensor | None = None) -> torch.Tensor:
        """Terminations at `s`; a failed simulation terminates (as `diverged`) and by nothing else."""
        if failed is None:
            failed = torch.zeros(self.num_envs, dtype=torch.bool)
        parts = {k: v & ~failed for k, v in self.termination_parts(s).items()}
        # a termination softened to a penalty for now ends nothing: its events go to the reward (`_reward`)
        self._soft_hits = {k: parts[k] for k in self.soft.entries if self.soft.penalized(k)}
        for k in self._soft_hits:
            parts[k] = torch.zeros_like(parts[k])
        parts["diverged"] = failed
        self._last_parts = parts  # why each episode ended, reported with its episode metrics
        out = torch.zeros(self.num_envs, dtype=torch.bool)
        for v in parts.values():
            out |= v
        return out

    def _step_physics(self) -> torch.Tensor:
        """One control period of physics for every simulation; returns the (N,) bool of those that failed.

        A simulation fails when MuJoCo raises for it (`SimulationError`: it kept its previous state), when it
        raises any of MuJoCo's warnings during the call (a NaN, Inf or huge value (> 1e10) in qpos, qvel, qacc
        or ctrl -- MuJoCo then silently resets that simulation to the model's qpos0 -- or a full contact or
        constraint buffer; MuJoCo Warp: a contact or constraint buffer overflow), or when its state is not finite
        or moves faster than `robot.max_qvel` afterwards (a diverging simulation grows for a few steps before
        MuJoCo's 1e10 threshold: those states are finite but must reach neither the rewards nor the networks).
        The backend clears the warning counters of the failed simulations, so that each failure is counted once;
        the message goes to MuJoCo's log (`runs.mujoco_log`: the run directory's mujoco.log during training and
        evaluation).
        """
        failed = torch.from_numpy(self.sim.step(self.decimation))
        failed |= ~(torch.isfinite(self._qpos).all(dim=1) & (self._qvel.abs() <= self.max_qvel).all(dim=1))
        self.sim_errors += int(failed.sum())
        return failed

    def _reward(self, s: SimState) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Sum of weighted reward terms, times the control period (so weights are per second)."""
        parts = {}
        total = torch.zeros(self.num_envs)
        for name, fn, weight, params in self._rewards:
            weight = weight * self._reward_scale.get(name, 1.0)
            if weight == 0.0:  # a faded term (past its fade, or outside training): not computed
                parts[name] = torch.zeros(self.num_envs)
                continue
            value = weight * fn(s, **params) * self.dt
            parts[name] = value
            total = total + value
        for name in self.soft.reward_names:  # per event (not per second) while the termination is soft, else 0
            hits = self._soft_hits.get(name[len("soft/"):])
            value = (self.soft.entries[name[len("soft/"):]].penalty * hits.float() if hits is not None
                     else torch.zeros(self.num_envs))
            parts[name] = value
            total = total + value
        return total, parts

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.generator.manual_seed(int(seed))

    # ------------------------------------------------------------------ logging
    def set_training_iteration(self, iteration: int | None) -> None:
        """The training iteration the next steps belong to, for the events', the terminations' and the task's
        curricula and the training episode length (None: full strength, the task's episode_s)."""
        for event in self._events:
            event.set_iteration(iteration)
        self.task.set_training_iteration(iteration)
        self.soft.set_iteration(iteration)
        self._reward_scale = {k: 0.0 if iteration is None else 1.0 - ramp_scale(ramp, iteration)
                              for k, ramp in self._reward_fades.items()}
        steps = self._episode_steps[iteration is not None]
        if steps != self.max_episode_steps:  # running episodes time out at the new length (staggered ones by it)
            self._step_limit[self._step_limit == self.max_episode_steps] = steps
            self._step_limit.clamp_(max=steps)
            self.max_episode_steps = steps

    def curriculum(self) -> dict[str, float]:
        """`curriculum/<name>`: the current strength of each event and task schedule that has a curriculum."""
        return {**{f"curriculum/{e.name}": e.scale for e in self._events if e.ramp is not None},
                **{f"curriculum/{k}": v for k, v in self.task.curriculum().items()},
                **{f"curriculum/{k}": v for k, v in self.soft.curriculum().items()},
                **{f"curriculum/reward/{k}": v for k, v in self._reward_scale.items()}}

    def pop_episode_stats(self) -> dict[str, Any]:
        """Statistics of the episodes finished since the last call (see `EpisodeStats.pop`)."""
        return self._episode.pop()
