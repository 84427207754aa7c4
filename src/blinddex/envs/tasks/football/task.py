"""The football task: its config schema and `FootballTask` (term tables, reset, curriculum, metrics)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, List, Optional

import torch
from omegaconf import MISSING

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.object_task import (ObjectTask, ObjectTaskCfg, object_obs_terms, object_plot_panels,
                                       object_reward_terms, term_illegal_ground_contact)
from blinddex.envs.events import fading, parse_ramped
from blinddex.envs.raised_leg import RaisedLeg, RaisedLegCfg, parse_share
from blinddex.envs.state import SimState
from blinddex.envs.task import Marker
from blinddex.envs.tasks.football import scene
from blinddex.envs.tasks.football.state import FootballState
from blinddex.envs.tasks.football.terms import (_torso, edit_ball_pose_and_velocity, edit_termination_references,
                                                foot_ball_dist, obs_ball_drift, obs_ball_pos, obs_foot_ball_contact,
                                                obs_object_state, obs_support_foot_drift, rew_foot_above_ball,
                                                rew_foot_ball_approach, rew_foot_ball_contact, rew_foot_lift_near_ball,
                                                rew_support_foot_motion, term_ball_displacement, term_ball_force,
                                                term_illegal_ball_contact, term_support_foot_motion)
from blinddex.errors import ConfigError

if TYPE_CHECKING:
    import mujoco


@dataclass
class SpawnCfg:
    x: List[float] = MISSING
    y: List[float] = MISSING
    first: Optional[List[float]] = MISSING  # (x, y) inside the rectangle: where a spawn curriculum starts
    ramp_iterations: Any = MISSING  # [start, full] or null (the full rectangle from the start); Any: an interpolation


@dataclass
class OnFootCfg(RaisedLegCfg):  # the kicking leg's raised pose (envs/raised_leg.py) and where the ball goes
    ball_offset: float = MISSING  # m: the ball up to this far (horizontally) from under the raised sole; 0 = under it


@dataclass
class BallCfg:
    radius: float = MISSING
    mass: List[float] = MISSING
    friction: List[float] = MISSING
    torsional_friction: float = MISSING
    rolling_friction: List[float] = MISSING
    solref_timeconst: float = MISSING
    dampratio: List[float] = MISSING
    spawn: SpawnCfg = field(default_factory=SpawnCfg)
    on_foot: OnFootCfg = field(default_factory=OnFootCfg)
    start_on_foot: Any = MISSING  # curriculum.start_on_object: {share, ramp_iterations} or null
    slow_ball: Any = MISSING  # curriculum.object_damping: {start_value, ramp_iterations} or null
    slow_ball_gate: Optional[float] = MISSING  # m: the slow ball damped only under a sole this far over it; null


@dataclass
class FootballCfg(ObjectTaskCfg):
    success_contact_s: float = MISSING
    kick_foot: str = MISSING
    support_foot: str = MISSING
    torso_body: str = MISSING
    sole_offset: List[float] = MISSING
    ball: BallCfg = field(default_factory=BallCfg)


class FootballTask(ObjectTask):
    """Find the ball by touch and trap it under the right foot, from standing; 6 s episodes."""

    name = "football"
    Config = FootballCfg
    variants = ("privileged", "distilled", "blind_nose", "blind_se")
    State = FootballState
    object_name, object_joint = "ball", scene.BALL_JOINT
    termination_edit = staticmethod(edit_termination_references)
    object_edit = ("ball_pose_and_velocity", edit_ball_pose_and_velocity)
    obs_terms = object_obs_terms(obs_object_state, {
        "foot_ball_contact": obs_foot_ball_contact,
        "ball_pos": obs_ball_pos,
        "support_foot_drift": obs_support_foot_drift,
        "ball_drift": obs_ball_drift,
    })
    # the critic's extra state; the last two are what terminations measure against (start and spawn points)
    privileged_terms = ("object_state", "foot_ball_contact", "base_lin_vel", "base_height", "feet_contact",
                        "support_foot_drift", "ball_drift")
    estimator_target_terms = ("ball_pos",)
    estimator_units = {"ball_pos": ("ball_pos_cm", 100.0)}  # the paper reports localization error in cm
    reward_terms = object_reward_terms({
        "foot_above_ball": rew_foot_above_ball,
        "foot_ball_contact": rew_foot_ball_contact,
        "foot_lift_near_ball": rew_foot_lift_near_ball,
        "foot_ball_approach": rew_foot_ball_approach,
        "support_foot_motion": rew_support_foot_motion,
    })
    termination_terms = {
        "fall": mdp.term_fall,
        "illegal_ball_contact": term_illegal_ball_contact,
        "illegal_ground_contact": term_illegal_ground_contact,
        "ball_displacement": term_ball_displacement,
        "ball_force": term_ball_force,
        "support_foot_motion": term_support_foot_motion,
    }
    metric_names = ("foot_ball_dist",)
    episode_metric_names = ("contact_time", "success", "first_contact_s", "first_touch_s")
    camera = {"lookat": (0.25, -0.1, 0.4), "distance": 2.3, "elevation": -28.0, "azimuth": 145.0}
    progress_keys = {"success": "episode/success", "contact_s": "episode/contact_time"}
    plot_panels = object_plot_panels((
        ("episode/contact_time", "right-foot-ball contact (s per episode)"),
        ("episode/foot_ball_dist", "right sole to ball, horizontal (m)"),
    ), estimator=("estimator/rmse_ball_pos_cm", "estimator: ball position RMS error (cm)"))
    figure_keys = ("episode/success", "episode/contact_time", "episode/length", "estimator/rmse_ball_pos_cm")

    @classmethod
    def edit_spec(cls, spec: mujoco.MjSpec, cfg) -> None:
        scene.add_ball(spec, cfg)

    def __init__(self, env, cfg):
        import mujoco

        super().__init__(env, cfg)
        self.ball = self.object
        self.ball_body = self.body_id(scene.BALL_BODY)
        self.ball_geom = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, scene.BALL_GEOM)
        self.ball_qpos_adr, self.ball_qvel_adr = self.ball.qpos_adr, self.ball.qvel_adr
        feet = self.extras["feet"]
        if cfg["kick_foot"] not in feet or cfg["support_foot"] not in feet:
            raise ValueError(f"football kick_foot / support_foot must be among robot.feet {feet}")
        self.extras.update({
            "kick_foot_body": self.body_id(cfg["kick_foot"]),
            "support_foot_body": self.body_id(cfg["support_foot"]),
            "sole_offset": torch.tensor(cfg["sole_offset"], dtype=torch.float32),
            "terminated": torch.zeros(self.num_envs, dtype=torch.bool),  # written by the env at every step
        })
        self._solref = env.expanded("geom_solref")
        self._on_foot = parse_share(cfg["ball"].get("start_on_foot"))
        self._slow = self._parse_object_damping(cfg["ball"].get("slow_ball"))
        # the ball's free-joint dof damping, per simulation, only with the curriculum (a shared model otherwise)
        self._dof_damping = env.expanded("dof_damping") if self._slow is not None else None
        gate = cfg["ball"].get("slow_ball_gate")
        if gate is not None and not float(gate) > 0.0:
            raise ConfigError(f"task.ball.slow_ball_gate must be a height > 0 (m, the sole centre over the ball "
                              f"centre: a side-press is below it), got {gate}")
        if gate is not None and self._slow is None:
            raise ConfigError(f"task.ball.slow_ball_gate={gate} gates the slow ball, which is off: set "
                              f"curriculum.object_damping too, or task.ball.slow_ball_gate=null")
        self._slow_gate = None if gate is None else float(gate)
        self._radius = float(cfg["ball"]["radius"])
        self._all_rows = torch.arange(self.num_envs)
        self._check_ball_offset(cfg["ball"]["on_foot"])
        # the kicking leg ("right") raised over the ball in a reverse curriculum's starts
        self._raised = RaisedLeg(env, cfg["kick_foot"].split("_")[0], cfg["ball"]["on_foot"], "task.ball.on_foot")
        self._ball_offset = float(cfg["ball"]["on_foot"].get("ball_offset", 0.0))  # older configs: under the sole
        if self._ball_offset > 0.0 and self._on_foot is None:
            raise ConfigError(f"task.ball.on_foot.ball_offset={self._ball_offset:g} moves the reverse curriculum's "
                              f"ball, which is off: set curriculum.start_on_object too, or "
                              f"task.ball.on_foot.ball_offset=0")
        self.set_training_iteration(None)  # the full rectangle until training sets an iteration

    curricula = ObjectTask.curricula + ("start_on_object", "object_damping")
    spawn_region = ("ball", "rectangle")

    @classmethod
    def check_curricula(cls, curriculum) -> None:
        super().check_curricula(curriculum)
        parse_share(curriculum.get("start_on_object"))
        cls._parse_object_damping(curriculum.get("object_damping"))

    @classmethod
    def _parse_object_damping(cls, entry) -> tuple[float, tuple[int, int]] | None:
        """`curriculum.object_damping` for football: (start_value N s/m, [start, full]) or None."""
        return parse_ramped(entry, "curriculum.object_damping", "start_value",
                                 lambda v: 0.0 < v < float("inf"),
                                 "a damping > 0 (N s/m; null switches the slow ball off)", "slow ball")

    def _check_ball_offset(self, c) -> None:
        """`ball.on_foot.ball_offset`: a distance >= 0 (the raised pose's ranges: `RaisedLeg`)."""
        offset = c.get("ball_offset", 0.0)
        if isinstance(offset, bool) or not isinstance(offset, (int, float)) or not 0.0 <= offset < float("inf"):
            raise ConfigError(f"task.ball.on_foot.ball_offset must be a distance >= 0 (m; 0 puts the ball under "
                              f"the raised sole), got {offset!r}")

    # -------------------------------------------------------------------- curriculum
    def set_training_iteration(self, iteration: int | None) -> None:
        """Reverse curriculum (`ball.start_on_foot`): the share of resets that start on the ball, full before
        `start`, falling linearly to 0 at `full`; 0 outside training. Slow ball (`ball.slow_ball`): the ball's
        linear damping at the next resets, `start_value` before `start`, falling linearly to 0 (the real ball) at
        `full`; 0 outside training. The spawn curriculum (the rectangle, a point at `ball.spawn.first` before
        `start`) and the balance assist: `ObjectTask`'s; all computed here, once per iteration, not at every
        reset."""
        super().set_training_iteration(iteration)
        self._on_foot_share = fading(self._on_foot, iteration)
        self._ball_damping = fading(self._slow, iteration)

    def curriculum(self) -> dict[str, float]:
        out = super().curriculum()
        if self._on_foot is not None:
            out["start_on_foot"] = self._on_foot_share
        if self._slow is not None:
            out["ball_damping"] = self._ball_damping
        return out

    def spawn_bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The x and y ranges balls are placed in now: the configured rectangle scaled toward `first` by the
        curriculum's strength (the full rectangle without a curriculum or outside training)."""
        return self._spawn_bounds

    # -------------------------------------------------------------------- events
    def randomize(self, ids: torch.Tensor) -> None:
        """Per-env ball physics: mass (inertia follows, a shell), sliding and rolling friction, bounciness; with
        the slow-ball curriculum, the damping of the ball's three translational dofs (a force -D v, N s/m)."""
        b, k = self.cfg["ball"], len(ids)
        r = float(b["radius"])
        mass = self._uniform(k, b["mass"])
        self._mass[ids, self.ball_body] = mass
        self._inertia[ids, self.ball_body] = (2.0 / 3.0 * mass * r * r)[:, None].expand(-1, 3)
        self._friction[ids, self.ball_geom, 0] = self._uniform(k, b["friction"])
        self._friction[ids, self.ball_geom, 1] = float(b["torsional_friction"])
        self._friction[ids, self.ball_geom, 2] = self._uniform(k, b["rolling_friction"])
        self._solref[ids, self.ball_geom, 0] = float(b["solref_timeconst"])
        self._solref[ids, self.ball_geom, 1] = self._uniform(k, b["dampratio"])
        if self._dof_damping is not None:
            a = self.ball_qvel_adr
            self._dof_damping[ids, a : a + 3] = self._ball_damping

    def place(self, ids: torch.Tensor) -> None:
        """The ball at rest inside the spawn rectangle (as the curriculum has grown it, during training), its
        spawn point recorded; during a reverse curriculum, a share of the rows raise the kicking leg and get the
        ball under its sole, or within `on_foot.ball_offset` of it, instead (`start_on_foot`)."""
        k = len(ids)
        bx, by = self.spawn_bounds()
        xy = torch.stack([self._uniform(k, bx), self._uniform(k, by)], dim=-1)
        on = self._raised.raise_share(ids, self._on_foot_share, self._uniform)  # held by the PD targets
        if on is not None:
            xy[on] = self._offset_from_sole(self._kick_sole(ids[on])[:, :2].double())
        z = torch.full((k, 1), float(self.cfg["ball"]["radius"]), dtype=torch.float64)
        self.ball.set_pose(ids, pos=torch.cat([xy, z], -1), quat=torch.tensor([1.0, 0.0, 0.0, 0.0]))
        self.ball.set_velocity(ids, lin=torch.zeros(3), ang=torch.zeros(3))
        self.state.ball_spawn_xy[ids] = xy.float()

    def pre_physics(self, action: torch.Tensor) -> None:
        """The balance assist's torque on the base for this control step (training only; none when off); with a
        gated slow ball, this step's ball damping."""
        super().pre_physics(action)
        if self._slow_gate is not None and self._dof_damping is not None:
            self._gate_ball_damping()

    def _gate_ball_damping(self) -> None:
        """Gated slow ball (`ball.slow_ball_gate` h): the ball's damping is the curriculum's D only while the kicking
        sole's centre is at least h over the ball centre and within a radius of it horizontally (a sole on its
        top), 0 otherwise: a side-press pushes a real ball away, a top-press stops a slow one."""
        sole, ball = self._kick_sole(self._all_rows).double(), self.ball.qpos()[:, :3]
        over = (sole[:, 2] - ball[:, 2] >= self._slow_gate) & ((sole[:, :2] - ball[:, :2]).norm(dim=-1) <= self._radius)
        a = self.ball_qvel_adr
        self._dof_damping[:, a : a + 3] = torch.where(over, self._ball_damping, 0.0)[:, None].to(
            self._dof_damping.dtype)

    def _offset_from_sole(self, sole_xy: torch.Tensor) -> torch.Tensor:
        """Where a raised start's ball goes: under the sole (`ball.on_foot.ball_offset` 0), or up to that far
        from it, uniform over the disc and then clamped into the full spawn rectangle, whose near edge keeps a
        ball off the standing leg's shin, so the foot must find a ball it does not hover over."""
        d = self._ball_offset
        if d <= 0.0:
            return sole_xy
        k, g = len(sole_xy), self.env.generator
        r = d * torch.rand(k, generator=g, dtype=torch.float64).sqrt()
        a = 2.0 * math.pi * torch.rand(k, generator=g, dtype=torch.float64)
        xy = sole_xy + torch.stack([r * a.cos(), r * a.sin()], dim=-1)
        spawn = self.cfg["ball"]["spawn"]
        lo = torch.tensor([float(spawn["x"][0]), float(spawn["y"][0])], dtype=torch.float64)
        hi = torch.tensor([float(spawn["x"][1]), float(spawn["y"][1])], dtype=torch.float64)
        return torch.maximum(torch.minimum(xy, hi), lo)

    def _kick_sole(self, rows: torch.Tensor) -> torch.Tensor:
        """The kicking sole's centre (k, 3) of rows `rows` from their last forwarded body poses (during a reset,
        before a `SimState` exists; `terms.kick_foot_point` is the same point from a state)."""
        return self.point_at_reset(rows, self.extras["kick_foot_body"], self.extras["sole_offset"])

    def held_pose(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The rows `place` raised in this reset and their whole start pose (one-shot: a later reset that raises
        none targets q_default)."""
        return self._raised.take()

    def post_physics(self, s: SimState) -> None:
        """Contact state, contact time and first-contact times, support-foot speed; once per control step."""
        st = self.state
        foot_ball = s.contact_count["ball_kick_foot"] > 0
        t = s.step.float() * s.dt
        st.foot_ball_contact = foot_ball
        self.track_touch(s, s.contact_count["ball_robot"] > 0)
        st.contact_time += foot_ball.float() * s.dt
        st.first_contact_s = torch.where(foot_ball & st.first_contact_s.isnan(), t, st.first_contact_s)
        xy = s.body_pos[:, self.extras["support_foot_body"], :2]
        st.support_foot_speed_sq = mu.l2((xy - st.support_foot_prev_xy) / s.dt)
        st.support_foot_prev_xy = xy.clone()
        st.foot_ball_dist_prev = st.foot_ball_dist
        st.foot_ball_dist = foot_ball_dist(s)

    def after_reset(self, ids: torch.Tensor) -> None:
        """Record where the support foot starts, once the reset state has been forwarded."""
        xy = self.env.body_positions(ids)[:, self.extras["support_foot_body"], :2]
        self.state.support_foot_start_xy[ids] = xy
        self.state.support_foot_prev_xy[ids] = xy
        a = self.ball_qpos_adr
        d = (self._kick_sole(ids)[:, :2] - self.env.qpos_rows(ids)[:, a : a + 2]).norm(dim=-1)
        self.state.foot_ball_dist[ids] = d
        self.state.foot_ball_dist_prev[ids] = d

    # -------------------------------------------------------------------- metrics
    def estimate_marker(self, s: SimState, estimate: torch.Tensor) -> list[Marker]:
        """The estimated ball (torso frame) in the world, drawn with the ball's radius."""
        pos, quat = _torso(s)
        r = float(self.cfg["ball"]["radius"])
        return [Marker("sphere", pos + mu.quat_rotate(quat, estimate[:, :3]), None, (r, r, r))]

    def step_metrics(self, s: SimState) -> dict[str, torch.Tensor]:
        return {"foot_ball_dist": self.state.foot_ball_dist}

    def episode_metrics(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        st = self.state
        contact = st.contact_time[rows].clone()
        return {
            "contact_time": contact,
            "success": (contact > float(self.cfg["success_contact_s"])).float(),
            "first_contact_s": st.first_contact_s[rows].clone(),
            "first_touch_s": st.first_touch_s[rows].clone(),
        }

    @classmethod
    def eval_metrics(cls, episodes):
        """`success_pct` (right-foot-ball contact > 1 s), `loc_err_cm` (the estimator's ball-position error over
        the episode), `contact_time_s`, `contact_pct` (episodes with any right-foot-ball contact) and
        `first_contact_s` (over those episodes)."""
        out = {"success_pct": 100.0 * float(episodes["success"].mean())}
        if "est_err/ball_pos_cm" in episodes:
            out["loc_err_cm"] = float(episodes["est_err/ball_pos_cm"].mean())
        out["contact_time_s"] = float(episodes["contact_time"].mean())
        first = episodes["first_contact_s"]
        out["contact_pct"] = 100.0 * float((~first.isnan()).float().mean())
        out["first_contact_s"] = float(first.nanmean()) if (~first.isnan()).any() else float("nan")
        return out

