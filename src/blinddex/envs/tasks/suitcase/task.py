"""The suitcase task: its config schema and `SuitcaseTask` (term tables, reset, metrics)."""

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
                                       object_reward_terms, term_illegal_ground_contact)
from blinddex.envs.state import SimState
from blinddex.envs.task import Marker
from blinddex.envs.tasks.suitcase import scene
from blinddex.envs.tasks.suitcase.state import SuitcaseState
from blinddex.envs.tasks.suitcase.terms import (case_tilt_cos, edit_case_and_table, edit_termination_references,
                                                hand_frame, handle_gap_point, joint_velocity_limits, lift_height,
                                                obs_case_pos, obs_case_rot6d, obs_case_size, obs_feet_timers,
                                                obs_hand_contacts, obs_object_state, plate_under_bar, rew_case_upright,
                                                rew_hand_alignment, rew_hand_to_handle, rew_handle_contact, rew_lift,
                                                rew_lift_load, term_feet_off_ground, term_foot_slide,
                                                term_illegal_case_contact, term_illegal_table_contact,
                                                term_joint_velocity, term_suitcase_drop, term_suitcase_tilt)

if TYPE_CHECKING:
    import mujoco


@dataclass
class CaseSpawnCfg:
    x: List[float] = MISSING
    y: List[float] = MISSING
    yaw_deg: float = MISSING
    first: Optional[List[float]] = MISSING  # (x, y) inside the square: where a spawn curriculum starts (yaw 0)
    ramp_iterations: Any = MISSING  # [start, full] or null (the full square and yaw range); Any: an interpolation


@dataclass
class CaseCfg:
    # a slender hard drill case (no public asset; typical drill cases 0.38-0.45 x 0.30-0.35 x 0.10-0.13 m, 2-4 kg)
    length: List[float] = MISSING     # m, along the bar
    height: List[float] = MISSING     # m
    thickness: List[float] = MISSING  # m, front to back
    mass: List[float] = MISSING         # kg
    recess_depth: float = MISSING    # m below the top surface (typical 30-40 mm)
    recess_span: float = MISSING     # m along the bar (typical 100-120 mm)
    bar_radius: float = MISSING     # m (a 22 mm bar; typical 20-25 mm), flush with the top surface
    friction: float = MISSING         # hard plastic
    spawn: CaseSpawnCfg = field(default_factory=CaseSpawnCfg)


@dataclass
class TableCfg:
    height: List[float] = MISSING  # m, the top surface above the floor
    near_edge_x: float = MISSING     # m ahead of the robot's starting pelvis
    thickness: float = MISSING       # m, the top slab
    depth: float = MISSING            # m, front to back
    width: float = MISSING            # m
    friction: float = MISSING


@dataclass
class HandCfg:
    half_size: List[float] = MISSING  # m: long, thin, wide
    pos: List[float] = MISSING  # in the wrist-yaw link's frame


@dataclass
class SuitcaseCfg(ObjectTaskCfg):
    success_lift_m: float = MISSING     # the case's bottom this far above the table top, not touching it ...
    success_hold_s: float = MISSING      # ... for this long without a break
    tip_deg: float = MISSING            # a case tilted more than this from upright has tipped
    torso_body: str = MISSING
    case: CaseCfg = field(default_factory=CaseCfg)
    table: TableCfg = field(default_factory=TableCfg)
    hand: HandCfg = field(default_factory=HandCfg)


class SuitcaseTask(ObjectTask):
    """Find the case by touch, insert the right hand under its handle bar and lift it clear; 8 s episodes."""

    name = "suitcase"
    Config = SuitcaseCfg
    variants = ("privileged", "distilled", "blind_nose", "blind_se", "blind_vs_nose", "blind_vs_se")
    State = SuitcaseState
    object_name, object_joint = "case", scene.CASE_JOINT
    termination_edit = staticmethod(edit_termination_references)
    object_edit = ("case_pose_velocity_and_table_height", edit_case_and_table)  # the privileged actor reads both
    obs_terms = object_obs_terms(obs_object_state, {
        "hand_contacts": obs_hand_contacts,
        "case_pos": obs_case_pos,
        "case_rot6d": obs_case_rot6d,
        "case_size": obs_case_size,
        "feet_timers": obs_feet_timers,
    })
    # the critic's extra state; `feet_timers` is what the feet terminations read
    privileged_terms = ("object_state", "hand_contacts", "base_lin_vel", "base_height", "feet_contact", "feet_timers")
    estimator_target_terms = ("case_pos", "case_rot6d", "case_size")
    estimator_units = {"case_pos": ("case_pos_cm", 100.0), "case_rot6d": ("case_rot6d", 1.0),
                       "case_size": ("case_size_cm", 100.0)}
    reward_terms = object_reward_terms({
        "hand_to_handle": rew_hand_to_handle,
        "hand_in_gap": rew_hand_to_handle,  # the same kernel, narrow: the insertion itself
        "hand_alignment": rew_hand_alignment,
        "handle_contact": rew_handle_contact,
        "lift": rew_lift,
        "lift_load": rew_lift_load,
        "case_upright": rew_case_upright,
    })
    termination_terms = {
        "fall": mdp.term_fall,
        "feet_off_ground": term_feet_off_ground,
        "foot_slide": term_foot_slide,
        "joint_velocity": term_joint_velocity,
        "suitcase_tilt": term_suitcase_tilt,
        "suitcase_drop": term_suitcase_drop,
        "illegal_table_contact": term_illegal_table_contact,
        "illegal_case_contact": term_illegal_case_contact,
        "illegal_ground_contact": term_illegal_ground_contact,
    }
    metric_names = ("hand_gap_dist",)
    episode_metric_names = ("success", "tipped", "lift_time", "max_lift", "first_touch_s", "first_handle_s",
                            "under_bar_s")
    camera = {"lookat": (0.35, -0.1, 0.75), "distance": 2.2, "elevation": -20.0, "azimuth": 140.0}
    progress_keys = {"success": "episode/success", "tipped": "episode/tipped"}
    plot_panels = object_plot_panels((
        ("episode/tipped", "tipped (fraction of finished episodes)"),
        ("episode/hand_gap_dist", "right hand to the handle gap (m, mean)"),
    ), estimator=("estimator/rmse_case_pos_cm", "estimator: case position RMS error (cm)"))
    figure_keys = ("episode/success", "episode/tipped", "episode/length", "estimator/rmse_case_pos_cm")

    @classmethod
    def edit_spec(cls, spec: mujoco.MjSpec, cfg) -> None:
        scene.add_scene(spec, cfg)

    def __init__(self, env, cfg):
        import mujoco

        super().__init__(env, cfg)
        m = env.model
        body = self.body_id
        geom = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        self.case = self.object
        self.case_body = body(scene.CASE_BODY)
        self.case_geoms = {g: geom(g) for g in scene.CASE_GEOMS}
        self.table_mocap = int(m.body_mocapid[body(scene.TABLE_BODY)])
        self.table_half_z = float(m.geom_size[geom("table_top"), 2])
        self.mocap_pos = env.mocap_positions()
        c = cfg["case"]
        self.extras.update({
            "right_hand_body": body(scene.HANDS[1]),
            "hand_offset": torch.tensor([float(v) for v in cfg["hand"]["pos"]]),
            "feet_body": tuple(body(f) for f in env.robot_cfg["feet"]),
            "joint_names": tuple(env.robot.joint_names),  # the joint-velocity limits' patterns match these
            "recess_depth": float(c["recess_depth"]),
            "bar_radius": float(c["bar_radius"]),
        })
        jv = (cfg.get("terminations") or {}).get("joint_velocity")
        if jv:  # a bad per-joint pattern is refused when the env is built, not at the first step
            joint_velocity_limits(self.extras["joint_names"], **jv)
        self._size = env.expanded("geom_size")
        self._gpos = env.expanded("geom_pos")
        self.set_training_iteration(None)  # the full square and yaw range until training sets an iteration

    spawn_region = ("case", "square")


    def randomize(self, ids: torch.Tensor) -> None:
        """Per-env case: size (geoms resized and moved), mass and the inertia of a solid box of that size; the
        case and table keep their friction under the robot's friction randomization."""
        import mujoco

        c, k = self.cfg["case"], len(ids)
        L, H, W = (self._uniform(k, c[key]) for key in ("length", "height", "thickness"))
        mass = self._uniform(k, c["mass"])
        geo = scene.case_geometry(L, H, W, float(c["recess_depth"]), float(c["recess_span"]), float(c["bar_radius"]))
        for name, (size, pos) in geo.items():
            g = self.case_geoms[name]
            self._size[ids, g] = size
            self._gpos[ids, g] = pos
            self._friction[ids, g, 0] = float(c["friction"])
        self._friction[ids, mujoco.mj_name2id(self.env.model, mujoco.mjtObj.mjOBJ_GEOM, "table_top"), 0] = float(
            self.cfg["table"]["friction"])
        self._mass[ids, self.case_body] = mass
        self._inertia[ids, self.case_body] = scene.box_inertia(mass, L, H, W)
        self.state.case_size[ids] = torch.stack([W, L, H], -1).float()
        self.state.case_mass[ids] = mass.float()

    def place(self, ids: torch.Tensor) -> None:
        """Table top at a random height; the case upright on it, inside the spawn square, yaw in range, at
        rest; the table's height and the case's resting height recorded."""
        c, t = self.cfg["case"], self.cfg["table"]
        k = len(ids)
        top = self._uniform(k, t["height"])
        self.mocap_pos[ids, self.table_mocap, 2] = top - self.table_half_z
        (x, y) = self._spawn_bounds  # the spawn square (a curriculum's share of it in training)
        xy = torch.stack([self._uniform(k, x), self._uniform(k, y)], -1)
        yaw_max = math.radians(self._yaw_max_deg)
        yaw = self._uniform(k, [-yaw_max, yaw_max])
        st = self.state
        z = top + st.case_size[ids, 2].double() / 2
        self.case.set_pose(ids, pos=torch.cat([xy, z[:, None]], -1), quat=mu.yaw_quat(yaw))
        self.case.set_velocity(ids, lin=torch.zeros(3), ang=torch.zeros(3))
        st.table_top[ids] = top.float()
        st.case_rest_z[ids] = z.float()

    def after_reset(self, ids: torch.Tensor) -> None:
        """Record where the feet start, once the reset state has been forwarded."""
        feet = self.env.body_positions(ids)[:, list(self.extras["feet_body"]), :2]
        self.state.feet_prev_xy[ids] = feet

    def post_physics(self, s: SimState) -> None:
        """Contacts, tipping, the held-clear timer, first touches, the feet's sliding."""
        ex, st, c, cfg = self.extras, self.state, s.contact_count, self.cfg
        t = s.step.float() * s.dt
        self.track_touch(s, (c["case_robot"] > 0) | (c["lhand_table"] + c["rhand_table"] > 0))
        handle = c["rhand_bar"] > 0
        st.first_handle_s = torch.where(handle & st.first_handle_s.isnan(), t, st.first_handle_s)
        st.under_bar_s = st.under_bar_s + s.dt * plate_under_bar(s).float()
        tipped = case_tilt_cos(s) < math.cos(math.radians(float(cfg["tip_deg"])))
        st.tipped_now = tipped
        st.tipped = st.tipped | tipped
        lift = lift_height(s)
        st.max_lift = torch.maximum(st.max_lift, lift)
        clear = (lift >= float(cfg["success_lift_m"])) & (c["case_table"] == 0) & ~tipped
        st.lift_run = torch.where(clear, st.lift_run + s.dt, torch.zeros_like(st.lift_run))
        st.lift_time = torch.maximum(st.lift_time, st.lift_run)
        on_floor = torch.stack([c[f] > 0 for f in ex["feet"]], -1)
        xy = s.body_pos[:, list(ex["feet_body"]), :2]
        speed = (xy - st.feet_prev_xy).norm(dim=-1) / s.dt
        st.foot_slide_speed = torch.where(on_floor & st.feet_on_floor, speed, torch.zeros_like(speed)).max(-1).values
        st.feet_prev_xy = xy.clone()
        st.feet_on_floor = on_floor
        air = ~on_floor.any(-1)
        st.airborne_s = torch.where(air, st.airborne_s + s.dt, torch.zeros_like(st.airborne_s))

    # -------------------------------------------------------------------- metrics
    def estimate_marker(self, s: SimState, estimate: torch.Tensor) -> list[Marker]:
        """The estimated case (pose and size, torso frame, brought to the world) as a box."""
        half = tuple(float(v) / 2 for v in estimate[0, 9:12].clamp_min(0.01))
        return [mdp.torso_frame_box(s, estimate[:, :3], estimate[:, 3:9], half)]

    def step_metrics(self, s: SimState) -> dict[str, torch.Tensor]:
        return {"hand_gap_dist": (hand_frame(s)[0] - handle_gap_point(s)).norm(dim=-1)}

    def episode_metrics(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        st = self.state
        held = st.lift_time[rows].clone()
        return {"success": (held >= float(self.cfg["success_hold_s"]) - 1e-4).float(),
                "tipped": st.tipped[rows].float(), "lift_time": held, "max_lift": st.max_lift[rows].clone(),
                "first_touch_s": st.first_touch_s[rows].clone(),
                "first_handle_s": st.first_handle_s[rows].clone(), "under_bar_s": st.under_bar_s[rows].clone()}

    @classmethod
    def extra_estimate_errors(cls, estimate, target, layout):
        """`full`: the Euclidean norm of the whole 12-D error (position m, 6-D rotation unitless, size m);
        `case_rot_deg`: the angle between the estimated and the true orientation."""
        pos, rot, size = layout["case_pos"], layout["case_rot6d"], layout["case_size"]
        full = torch.cat([estimate[:, pos] - target[:, pos], estimate[:, rot] - target[:, rot],
                          estimate[:, size] - target[:, size]], -1)
        return {"full": full.norm(dim=-1), "case_rot_deg": rotation_angle_deg(estimate[:, rot], target[:, rot])}

    @classmethod
    def eval_metrics(cls, episodes):
        """`success_pct` (held clear of the table: bottom >= 3 cm above the top, not touching it, upright, for
        >= 0.5 s), `tipping_pct` (tilted past 30° at any time); the estimator's errors, each the mean over an
        episode's steps, averaged over episodes: `se_err` (the norm of the 12-D error of position in m, 6-D
        rotation, size in m — our definition of the paper's "SE error (full)", 0.24-0.34 there),
        `pos_err_cm`, `rot_err_deg`, `size_err_cm`; `touch_pct` (episodes touching case or table) and
        `handle_pct` (episodes in which the right hand touched the bar), `under_bar_pct` (in which it touched the
        bar from below: inserted, `plate_under_bar`) and `under_bar_s` (the mean time it did per episode)."""
        out = {"success_pct": 100.0 * float(episodes["success"].mean()),
               "tipping_pct": 100.0 * float(episodes["tipped"].mean())}
        for key, name in (("est_err/full", "se_err"), ("est_err/case_pos_cm", "pos_err_cm"),
                          ("est_err/case_rot_deg", "rot_err_deg"), ("est_err/case_size_cm", "size_err_cm")):
            if key in episodes:
                out[name] = float(episodes[key].mean())
        out["touch_pct"] = 100.0 * float((~episodes["first_touch_s"].isnan()).float().mean())
        out["handle_pct"] = 100.0 * float((~episodes["first_handle_s"].isnan()).float().mean())
        if "under_bar_s" in episodes:  # recorded since 2026-12-24
            out["under_bar_pct"] = 100.0 * float((episodes["under_bar_s"] > 0).float().mean())
            out["under_bar_s"] = float(episodes["under_bar_s"].mean())
        out["max_lift_cm"] = 100.0 * float(episodes["max_lift"].mean())
        return out
