"""The skateboard task: its config schema and `SkateboardTask` (term tables, reset, randomization, metrics)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, List, Optional

import torch
from omegaconf import MISSING

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.math_utils import rotation_angle_deg
from blinddex.envs.object_task import (ObjectTask, ObjectTaskCfg, object_obs_terms, object_plot_panels,
                                       object_reward_terms, sole_points, term_illegal_ground_contact)
from blinddex.envs.events import fading
from blinddex.envs.raised_leg import RaisedLeg, RaisedLegCfg, parse_share
from blinddex.envs.state import SimState
from blinddex.envs.task import Marker
from blinddex.envs.tasks.skateboard import scene
from blinddex.envs.tasks.skateboard.scene import BOARD_BODY, BOARD_HINGES, BOARD_JOINT, TRUCKS, BoardCfg
from blinddex.envs.tasks.skateboard.state import SkateboardState
from blinddex.envs.tasks.skateboard.terms import (board_pos_w, board_quat_w, bolt_points,
                                                  edit_board_pose_and_velocity, edit_termination_references,
                                                  obs_board_drift, obs_board_pos, obs_board_rot6d, obs_feet_on_deck,
                                                  obs_object_state, obs_touch_state, rew_deck_level,
                                                  rew_feet_on_bolts, rew_feet_on_deck, rew_torso_over_board,
                                                  term_board_displacement, term_board_force, term_board_slip,
                                                  term_board_tilt, term_contact_timing, term_foot_lift,
                                                  term_illegal_board_contact)
from blinddex.errors import ConfigError

if TYPE_CHECKING:
    import mujoco


@dataclass
class BoardSpawnCfg:
    x: List[float] = MISSING
    y: List[float] = MISSING
    yaw_deg: float = MISSING
    first: Optional[List[float]] = MISSING  # (x, y) inside the rectangle: where a spawn curriculum starts (yaw 0)
    ramp_iterations: Any = MISSING  # [start, full] or null (the full rectangle and yaw range); Any: an interpolation


@dataclass
class BoardRandomCfg:
    mass_scale: List[float] = MISSING
    deck_friction: List[float] = MISSING
    tilt_stiffness_scale: List[float] = MISSING


@dataclass
class OnDeckCfg(RaisedLegCfg):  # the right leg's raised pose (envs/raised_leg.py) and where the deck goes under it
    sole_from_centre: float = MISSING  # m along the board's axis from its centre to under the raised sole (< 0: behind)
    both_feet: float = MISSING  # the share of those starts that stand on the deck with both feet (stance.py) instead
    stride: float = MISSING  # m between the two soles along the deck (the left one forward)
    half_width: float = MISSING  # m from the pelvis's y to each sole
    crouch: float = MISSING  # m the pelvis stands lower than the standing start raised by the deck's height


@dataclass
class BoardTaskCfg(BoardCfg):
    spawn: BoardSpawnCfg = field(default_factory=BoardSpawnCfg)
    randomize: BoardRandomCfg = field(default_factory=BoardRandomCfg)
    on_deck: OnDeckCfg = field(default_factory=OnDeckCfg)
    start_on_deck: Any = MISSING  # curriculum.start_on_object: {share, ramp_iterations} or null


@dataclass
class SkateboardCfg(ObjectTaskCfg):
    success_mount_s: float = MISSING
    torso_body: str = MISSING
    sole_offset: List[float] = MISSING
    board: BoardTaskCfg = field(default_factory=BoardTaskCfg)


class SkateboardTask(ObjectTask):
    """Find the board by feel and mount it with both feet over the bolts; 12 s episodes."""

    name = "skateboard"
    Config = SkateboardCfg
    variants = ("privileged", "distilled", "blind_nose", "blind_se")
    State = SkateboardState
    object_name, object_joint = "board", BOARD_JOINT
    termination_edit = staticmethod(edit_termination_references)
    object_edit = ("board_pose_and_velocity", edit_board_pose_and_velocity)
    obs_terms = object_obs_terms(obs_object_state, {
        "feet_on_deck": obs_feet_on_deck,
        "board_pos": obs_board_pos,
        "board_rot6d": obs_board_rot6d,
        "episode_time": mdp.obs_episode_time,
        "board_drift": obs_board_drift,
        "touch_state": obs_touch_state,
    })
    # the critic's extra state; the last three are what terminations read (time, timers, the spawn point)
    privileged_terms = ("object_state", "feet_on_deck", "base_lin_vel", "base_height", "feet_contact",
                        "episode_time", "board_drift", "touch_state")
    estimator_target_terms = ("board_pos", "board_rot6d")
    estimator_units = {"board_pos": ("board_pos_cm", 100.0), "board_rot6d": ("board_rot6d", 1.0)}
    reward_terms = object_reward_terms({
        "feet_on_bolts": rew_feet_on_bolts,
        "feet_near_bolts": rew_feet_on_bolts,  # the same kernel, wider: a gradient from where the robot starts
        "torso_over_board": rew_torso_over_board,
        "feet_on_deck": rew_feet_on_deck,
        "deck_level": rew_deck_level,
    })
    termination_terms = {
        "fall": mdp.term_fall,
        "illegal_board_contact": term_illegal_board_contact,
        "illegal_ground_contact": term_illegal_ground_contact,
        "board_force": term_board_force,
        "board_displacement": term_board_displacement,
        "board_tilt": term_board_tilt,
        "board_slip": term_board_slip,
        "foot_lift": term_foot_lift,
        "contact_timing": term_contact_timing,
    }
    metric_names = ("feet_bolt_dist",)
    episode_metric_names = ("mount_time", "success", "first_touch_s")
    camera = {"lookat": (0.5, 0.0, 0.4), "distance": 2.6, "elevation": -25.0, "azimuth": 150.0}
    progress_keys = {"success": "episode/success", "mount_s": "episode/mount_time"}
    plot_panels = object_plot_panels((
        ("episode/mount_time", "longest time with both feet on the deck (s)"),
        ("episode/feet_bolt_dist", "soles to bolts (m, mean)"),
    ), estimator=("estimator/rmse_board_pos_cm", "estimator: board position RMS error (cm)"))
    figure_keys = ("episode/success", "episode/mount_time", "episode/length", "estimator/rmse_board_pos_cm")

    @classmethod
    def edit_spec(cls, spec: mujoco.MjSpec, cfg) -> None:
        """Add the board (a free body; reset places it) and its contact sensors."""
        scene.add_board_and_sensors(spec, cfg)

    def __init__(self, env, cfg):
        import mujoco

        super().__init__(env, cfg)
        m = env.model
        body = self.body_id
        feet = self.extras["feet"]
        if feet != ("left_ankle_roll_link", "right_ankle_roll_link"):
            raise ValueError(f"the skateboard task expects robot.feet = left/right ankle roll links, not {feet}")
        self.board = self.object
        b = cfg["board"]
        self.board_bodies = [body(BOARD_BODY)] + [body(f"truck_{t}") for t in TRUCKS] + [
            body(f"wheel_{t}_{s}") for t in TRUCKS for s in ("left", "right")]
        self.deck_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body(BOARD_BODY)]
        self.wheel_geoms = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"wheel_{t}_{side}")
                            for t in TRUCKS for side in ("left", "right")]
        self.tilt_joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"tilt_{t}") for t in TRUCKS]
        top = float(b["thickness"]) / 2
        self.extras.update({
            "feet_body": tuple(body(f) for f in feet),
            "sole_offset": torch.tensor(cfg["sole_offset"], dtype=torch.float32),
            "bolt_offsets": torch.tensor([[float(b["wheelbase"]) / 2, 0.0, top],
                                          [-float(b["wheelbase"]) / 2, 0.0, top]]),
            # the contact-timing termination's deadline (s; the episode's length when that termination is off)
            "contact_deadline_s": torch.tensor(float((cfg["terminations"].get("contact_timing") or
                                                      {"max_first_touch_s": cfg["episode_s"]})["max_first_touch_s"])),
        })
        self._stiffness = env.expanded("jnt_stiffness")
        self._nominal_mass = torch.as_tensor(m.body_mass[self.board_bodies]).clone()
        self._nominal_inertia = torch.as_tensor(m.body_inertia[self.board_bodies]).clone()
        self._on_deck = parse_share(b.get("start_on_deck"))
        self._raised = RaisedLeg(env, "right", b["on_deck"], "task.board.on_deck")
        along = b["on_deck"]["sole_from_centre"]
        half = float(b["flat_length"]) / 2
        if isinstance(along, bool) or not isinstance(along, (int, float)) or not -half <= along <= half:
            raise ConfigError(f"task.board.on_deck.sole_from_centre must lie on the deck's flat section, within "
                              f"[{-half:g}, {half:g}] m of its centre, got {along!r}")
        self._split, self._split_held = self._solve_split(b), None
        self.set_training_iteration(None)  # the full rectangle and yaw range until training sets an iteration

    def _solve_split(self, b):
        """The two-foot start's split stance (stance.py), solved once when `on_deck.both_feet` > 0, else None; a
        share outside [0, 1] or a stance the legs cannot reach is one error naming the keys."""
        from blinddex.envs.tasks.skateboard.stance import solve_split_stance

        c = b["on_deck"]
        share = c["both_feet"]
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0.0 <= share <= 1.0:
            raise ConfigError(f"task.board.on_deck.both_feet must be a share in [0, 1], got {share!r}")
        if share == 0.0:
            return None
        deck_top = float(b["wheel_radius"]) + float(b["truck_drop"]) + float(b["thickness"])
        fit = solve_split_stance(self.env.model, self.env.robot.keyframe, self.env.robot.base_qpos_adr,
                                 self.extras["feet_body"], self.extras["sole_offset"].tolist(), deck_top,
                                 float(c["stride"]), float(c["half_width"]), float(c["crouch"]))
        if fit.pos_err > 0.005 or fit.flat_deg > 2.0 or fit.yaw_deg > 2.0:
            raise ConfigError(f"task.board.on_deck: the legs cannot stand in the split stance stride={c['stride']}, "
                              f"half_width={c['half_width']}, crouch={c['crouch']} (a sole {100 * fit.pos_err:.1f} cm "
                              f"off, {fit.flat_deg:.0f} deg from flat, {fit.yaw_deg:.0f} deg from forward); shorten the "
                              f"stride or deepen the crouch")
        names = list(self.env.robot.joint_names)
        idx = torch.tensor([names.index(j) for j in fit.joints])
        return float(share), idx, torch.tensor(list(fit.joints.values())), fit.rise

    spawn_region = ("board", "rectangle")
    curricula = ObjectTask.curricula + ("start_on_object",)

    @classmethod
    def check_curricula(cls, curriculum) -> None:
        super().check_curricula(curriculum)
        parse_share(curriculum.get("start_on_object"))

    def set_training_iteration(self, iteration: int | None) -> None:
        """Reverse curriculum (`board.start_on_deck`): the share of resets that start with the right sole over
        the deck, full before `start`, falling linearly to 0 at `full`; 0 outside training. The spawn curriculum
        and the balance assist: `ObjectTask`'s."""
        super().set_training_iteration(iteration)
        self._on_deck_share = fading(self._on_deck, iteration)

    def curriculum(self) -> dict[str, float]:
        out = super().curriculum()
        if self._on_deck is not None:
            out["start_on_deck"] = self._on_deck_share
        return out


    def randomize(self, ids: torch.Tensor) -> None:
        """Per-env board physics: one mass scale for all its parts (inertias follow), deck friction, bushings."""
        r, k = self.cfg["board"]["randomize"], len(ids)
        scale = self._uniform(k, r["mass_scale"])
        bodies = torch.tensor(self.board_bodies)
        self._mass[ids[:, None], bodies[None, :]] = self._nominal_mass[None, :] * scale[:, None]
        self._inertia[ids[:, None], bodies[None, :]] = self._nominal_inertia[None] * scale[:, None, None]
        friction = self._uniform(k, r["deck_friction"])
        for g in self.deck_geoms:
            self._friction[ids, g, 0] = friction
        for g in self.wheel_geoms:  # the robot's friction randomization touched every geom: the wheels keep theirs
            self._friction[ids, g, 0] = float(self.cfg["board"]["wheel_friction"])
        stiff = self._uniform(k, r["tilt_stiffness_scale"]) * float(self.cfg["board"]["tilt_stiffness"])
        for j in self.tilt_joints:
            self._stiffness[ids, j] = stiff

    def place(self, ids: torch.Tensor) -> None:
        """The board at rest on its wheels inside the spawn rectangle, yaw in range (both as the spawn curriculum
        has grown them, during training), its spawn point recorded; during a reverse curriculum, a share of the
        rows raise the right leg and get the board, straight, under its sole instead (`start_on_deck`: the sole
        over the deck's axis, `on_deck.sole_from_centre` from its centre)."""
        env, b = self.env, self.cfg["board"]
        k = len(ids)
        self._split_held = None
        (x0, x1), (y0, y1) = self._spawn_bounds
        xy = torch.stack([self._uniform(k, [x0, x1]), self._uniform(k, [y0, y1])], dim=-1)
        yaw = self._uniform(k, [-math.radians(self._yaw_max_deg), math.radians(self._yaw_max_deg)])
        on = self._raised.raise_share(ids, self._on_deck_share, self._uniform)  # held by the PD targets
        if on is not None:
            sole = self.point_at_reset(ids[on], self.extras["feet_body"][1], self.extras["sole_offset"])
            xy[on] = sole[:, :2].double() - torch.tensor([float(b["on_deck"]["sole_from_centre"]), 0.0],
                                                         dtype=torch.float64)
            yaw[on] = 0.0
            if self._split is not None:
                both = torch.rand(int(on.sum()), generator=env.generator) < self._split[0]
                if both.any():
                    rows = on.nonzero().squeeze(-1)[both]
                    xy[rows] = self._stand_split(ids[rows])
        z = torch.full((k, 1), float(b["wheel_radius"]) + float(b["truck_drop"]) + float(b["thickness"]) / 2,
                       dtype=torch.float64)
        self.board.set_pose(ids, pos=torch.cat([xy, z], -1), quat=mu.yaw_quat(yaw))
        self.board.set_velocity(ids, lin=torch.zeros(3), ang=torch.zeros(3))
        env.reset_passive_joints(ids, BOARD_HINGES)
        self.state.board_spawn_xy[ids] = xy.float()

    def _stand_split(self, rows: torch.Tensor) -> torch.Tensor:
        """Rows `rows` (raised by the one-foot start) into the split stance: its leg joints, the pelvis raised,
        forwarded; their start pose kept for `held_pose`; returns the soles' midpoint (k, 2), where the board's
        centre goes."""
        env = self.env
        _, idx, offsets, rise = self._split
        q = env.joint_positions(rows)
        q[:, idx] = env.q_default[idx] + offsets
        env.set_joint_positions(rows, q)
        env.root.translate(rows, torch.tensor([0.0, 0.0, rise]).expand(len(rows), 3))
        env.sim.forward(rows.numpy())
        self._split_held = (rows, q)
        feet = self.extras["feet_body"]
        soles = [self.point_at_reset(rows, f, self.extras["sole_offset"]) for f in feet]
        return (0.5 * (soles[0] + soles[1]))[:, :2].double()

    def held_pose(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The rows `place` raised in this reset and their whole start pose (one-shot): the split stance's for the
        rows it stood on the deck with both feet."""
        held, split, self._split_held = self._raised.take(), self._split_held, None
        if held is not None and split is not None:
            rows, q = held
            q = q.clone()
            match = rows[:, None] == split[0][None, :]
            if not bool(match.any(0).all()):  # the split rows are raised rows (`place`)
                raise RuntimeError("a two-foot start row is not among the reset's raised rows")
            q[match.float().argmax(0)] = split[1]
            held = (rows, q)
        return held

    def post_physics(self, s: SimState) -> None:
        """Which feet are on the deck and the floor, the soles' slide over the deck, the flight time, the running
        and longest two-foot mount, first touch; once per control step."""
        st, feet = self.state, self.extras["feet"]
        on_deck = torch.stack([s.contact_count[f"board_{f}"] > 0 for f in feet], -1)
        on_board = torch.stack([s.contact_count[f"boardall_{f}"] > 0 for f in feet], -1)
        on_floor = torch.stack([s.contact_count[f] > 0 for f in feet], -1)
        # the soles' slide over the deck: their move in the board's frame, in the deck's plane, while on it
        q = board_quat_w(s).float()[:, None].expand(-1, 2, 4)
        soles = mu.quat_rotate_inverse(q.reshape(-1, 4),
                                       (sole_points(s) - board_pos_w(s).float()[:, None]).reshape(-1, 3))
        soles = soles.reshape(-1, 2, 3)
        moved = (soles - st.soles_in_board)[..., :2].norm(dim=-1) / s.dt
        st.deck_slip = torch.where(on_deck & st.feet_on_deck, moved, torch.zeros_like(moved)).max(-1).values
        st.soles_in_board = soles
        st.feet_on_deck = on_deck
        st.feet_on_floor = on_floor
        airborne = ~(on_board | on_floor).any(-1)
        st.flight_s = torch.where(airborne, st.flight_s + s.dt, torch.zeros_like(st.flight_s))
        self.track_touch(s, s.contact_count["board_robot"] > 0)
        both = on_deck.all(-1)
        st.mount_run = torch.where(both, st.mount_run + s.dt, torch.zeros_like(st.mount_run))
        st.mount_time = torch.maximum(st.mount_time, st.mount_run)

    # -------------------------------------------------------------------- metrics
    def estimate_marker(self, s: SimState, estimate: torch.Tensor) -> list[Marker]:
        """The estimated board (its pose in the torso frame, brought to the world) as a deck-sized box, as the
        paper's figure draws it."""
        b = self.cfg["board"]
        half = (float(b["flat_length"]) / 2 + float(b["kick_length"]) + float(b["width"]) / 2,
                float(b["width"]) / 2, float(b["thickness"]) / 2)
        return [mdp.torso_frame_box(s, estimate[:, :3], estimate[:, 3:9], half)]

    def step_metrics(self, s: SimState) -> dict[str, torch.Tensor]:
        soles, bolts = sole_points(s), bolt_points(s)
        d = lambda i, j: (soles[:, i] - bolts[:, j]).norm(dim=-1)  # noqa: E731
        return {"feet_bolt_dist": 0.5 * torch.minimum(d(0, 0) + d(1, 1), d(0, 1) + d(1, 0))}

    def episode_metrics(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        st = self.state
        mount = st.mount_time[rows].clone()
        # a run of exactly 2 s is 100 control steps; the float sum of 0.02 s steps is compared with a margin
        return {"mount_time": mount, "success": (mount >= float(self.cfg["success_mount_s"]) - 1e-4).float(),
                "first_touch_s": st.first_touch_s[rows].clone()}

    @classmethod
    def extra_estimate_errors(cls, estimate, target, layout):
        """`pose`: the Euclidean norm of the whole 9-D error (position in m, 6-D rotation unitless);
        `board_rot_deg`: the angle between the estimated and the true orientation."""
        pos, rot = layout["board_pos"], layout["board_rot6d"]
        full = torch.cat([estimate[:, pos] - target[:, pos], estimate[:, rot] - target[:, rot]], dim=-1)
        return {"pose": full.norm(dim=-1), "board_rot_deg": rotation_angle_deg(estimate[:, rot], target[:, rot])}

    @classmethod
    def eval_metrics(cls, episodes):
        """`success_pct` (both feet on the deck together for >= 2 s); the estimator's errors, each the mean over an
        episode's steps, averaged over episodes: `pose_err` (the norm of the 9-D error of position in m and 6-D
        rotation, unitless — our definition: the paper prints a "pose error over episode" of 0.098-0.110
        without defining it),
        `pos_err_cm` (board position) and `rot_err_deg` (the angle between estimated and true orientation);
        `mount_time_s` (the longest two-foot mount) and `touch_pct` (episodes in which the robot touched the board)."""
        out = {"success_pct": 100.0 * float(episodes["success"].mean())}
        if "est_err/pose" in episodes:
            out["pose_err"] = float(episodes["est_err/pose"].mean())
        if "est_err/board_pos_cm" in episodes:
            out["pos_err_cm"] = float(episodes["est_err/board_pos_cm"].mean())
        if "est_err/board_rot_deg" in episodes:
            out["rot_err_deg"] = float(episodes["est_err/board_rot_deg"].mean())
        out["mount_time_s"] = float(episodes["mount_time"].mean())
        out["touch_pct"] = 100.0 * float((~episodes["first_touch_s"].isnan()).float().mean())
        return out
