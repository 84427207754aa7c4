"""Skateboard mounting (paper: "Blind Skateboard Mounting"): find a randomly placed board by feel and step onto it.

The board is placed in front of the standing robot (centre in a 0.2 m x 0.5 m rectangle, yaw within ±22.5°);
the robot must mount it with both feet over the bolts. An episode succeeds when both feet stay on the deck
together for 2 s. Weights, ranges and thresholds live in conf/task/skateboard.yaml.

The board is written here with `mujoco.MjSpec` (no asset to download): a free body `board` (the deck) with
two trucks and four passive wheels.

- **Deck**: a flat middle section and two kicks (nose, tail) inclined upwards, each ending in a half-disc (the
  "inclined semicircular ends" the paper's robot learns to touch). Grip tape: high friction.
- **Trucks**: each hangs from the deck by a steer hinge (about the deck's normal) and a tilt hinge (about the
  deck's long axis), the tilt sprung and damped and limited. An equality constraint couples them as a real
  truck's inclined kingpin does: tan(steer) = tan(rake) * sin(tilt), where tilt is the deck's lean relative to
  the truck — with the sign that turns the board *into* its lean (lean right -> the front truck steers right,
  the rear truck left, the board turns right). MuJoCo couples joints by a polynomial, so the relation is its
  Taylor expansion to third order (4e-6 rad short of exact at the ±0.1 rad tilt limit with a 45° rake).
- **Wheels**: passive hinges about the axles; cylinders with sliding friction, so the board rolls along its
  major axis and resists sliding across it.

Every mass is explicit (set per geom, so each inertia follows from its shape); see `BoardCfg` for each value
and its source. Sources: DHAL (the paper adapts its board: deck 0.75 x 0.25 x 0.02 m, 1.0 kg; trucks 0.5 kg
with a Kp 100 / Kd 10 tilt spring; wheels r 0.03 m, width 0.044 m, 0.2 kg, track 0.20 m, 0.07 m below the
truck), HUSKY (lean-to-steer, deck 0.8 x 0.2 m, wheelbase 0.40 m, steer within ±0.1 rad) and real boards
(~0.8 m long, kicks inclined 15-20°, 2-3.5 kg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, List

import torch
from omegaconf import MISSING

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.math_utils import matrix_from_6d, rotation_6d, rotation_angle_deg  # noqa: F401 (re-exported)
from blinddex.envs.object_task import (ObjectTask, obs_feet_contact, object_obs_terms,  # noqa: F401 (re-exported)
                                       object_plot_panels, object_reward_terms, sole_points,
                                       term_illegal_ground_contact)
from blinddex.envs.state import SimState
from blinddex.envs.task import Marker, TaskCfg

if TYPE_CHECKING:  # the simulator is imported where a scene is built, so the task registry loads without it
    import mujoco

BOARD_BODY, BOARD_JOINT = "board", "board_joint"
TRUCKS = ("front", "rear")


@dataclass
class BoardCfg:
    # deck (real board / HUSKY: 0.8 m long, 0.2 m wide; DHAL 0.02 m thick)
    flat_length: float = 0.47          # m, the flat section between the kick bends
    width: float = 0.21                # m (real decks 0.20-0.21; HUSKY 0.20)
    thickness: float = 0.015           # m (7-ply maple ~12 mm + grip; DHAL 0.02)
    kick_length: float = 0.07          # m, straight part of each kick before its half-disc end (r = width / 2)
    kick_deg: float = 18.0             # inclination of nose and tail (real boards 15-20°)
    deck_mass: float = 1.0             # kg (DHAL 1.0; a real deck 1.0-1.4)
    deck_friction: float = 1.0         # grip tape
    # trucks (DHAL)
    wheelbase: float = 0.40            # m between the truck pivots (HUSKY 0.40 for a 0.8 m deck; DHAL 0.485)
    truck_mass: float = 0.5            # kg each (DHAL 0.5; real trucks 0.3-0.4)
    truck_drop: float = 0.07           # m from the deck's underside to the axle (DHAL 0.07)
    tilt_limit: float = 0.1            # rad, the deck's lean relative to a truck (HUSKY steer ±0.1, DHAL ±0.05)
    tilt_stiffness: float = 100.0      # N m / rad, the bushings (DHAL Kp 100)
    tilt_damping: float = 10.0         # N m s / rad (DHAL Kd 10)
    rake_deg: float = 45.0             # kingpin rake: steer = atan(tan(rake) sin(tilt)) (a common truck ~45-50°)
    # wheels (DHAL)
    wheel_radius: float = 0.03         # m
    wheel_width: float = 0.044         # m
    wheel_mass: float = 0.2            # kg each (DHAL 0.2; a real 52 mm wheel with bearings ~0.1)
    track: float = 0.20                # m between the wheel centres of an axle (DHAL 0.20)
    wheel_friction: float = 0.9        # urethane on the floor: sliding across the wheels is resisted
    wheel_damping: float = 1.0e-4      # N m s / rad, the bearings (nearly free)

    @property
    def deck_height(self) -> float:
        """Height of the deck's underside above the floor when all four wheels touch it."""
        return self.wheel_radius + self.truck_drop

    @property
    def total_mass(self) -> float:
        return self.deck_mass + 2 * self.truck_mass + 4 * self.wheel_mass


def steer_coefficients(rake_deg: float, sign: float) -> list[float]:
    """MuJoCo joint-equality polycoef (steer = c0 + c1 t + c2 t^2 + c3 t^3 + c4 t^4) for
    steer = sign * atan(tan(rake) * sin(t)), expanded to third order in the tilt t."""
    k = math.tan(math.radians(rake_deg))
    return [0.0, sign * k, 0.0, -sign * (k / 6.0 + k**3 / 3.0), 0.0]


def steer_of_tilt(tilt: float, rake_deg: float) -> float:
    """The exact lean-to-steer relation (the front truck's sign)."""
    return math.atan(math.tan(math.radians(rake_deg)) * math.sin(tilt))


def add_board(spec: mujoco.MjSpec, cfg: BoardCfg, pos=(0.6, 0.0)) -> None:
    """Add the skateboard (free body `board`) to `spec`, standing on its wheels at `pos` (x, y), facing +x."""
    import mujoco

    c = cfg
    h = c.thickness / 2
    board = spec.worldbody.add_body(name=BOARD_BODY, pos=[pos[0], pos[1], c.deck_height + h])
    board.add_freejoint(name=BOARD_JOINT)
    # deck mass split over its geoms by volume (so the deck's inertia follows its shape)
    kick_angle = math.radians(c.kick_deg)
    r_end = c.width / 2
    vol_flat = c.flat_length * c.width
    vol_kick = c.kick_length * c.width
    vol_disc = math.pi * r_end**2 / 2  # the half of each end disc outside the kick box
    total = vol_flat + 2 * (vol_kick + vol_disc)
    mass = lambda v: c.deck_mass * v / total  # noqa: E731
    grip = dict(friction=[c.deck_friction, 0.005, 0.0001], rgba=[0.15, 0.15, 0.15, 1.0], condim=3)
    board.add_geom(name="deck", type=mujoco.mjtGeom.mjGEOM_BOX, size=[c.flat_length / 2, c.width / 2, h],
                   mass=mass(vol_flat), **grip)
    for end, s in (("nose", 1.0), ("tail", -1.0)):
        # the kick box starts at the bend and rises at kick_deg; its half-disc end is centred at its far edge
        bend = s * c.flat_length / 2
        cx = bend + s * (c.kick_length / 2) * math.cos(kick_angle)
        cz = (c.kick_length / 2) * math.sin(kick_angle)
        quat = _quat_y(-s * kick_angle)
        board.add_geom(name=f"deck_{end}", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[c.kick_length / 2, c.width / 2, h], pos=[cx, 0.0, cz], quat=quat,
                       mass=mass(vol_kick), **grip)
        ex = bend + s * c.kick_length * math.cos(kick_angle)
        ez = c.kick_length * math.sin(kick_angle)
        # a full disc (the half inside the kick box adds nothing to the surface; its mass counts the outer half)
        board.add_geom(name=f"deck_{end}_round", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r_end, h, 0.0],
                       pos=[ex, 0.0, ez], quat=quat, mass=mass(vol_disc), **grip)  # axis = the kick's normal
    for name, s in zip(TRUCKS, (1.0, -1.0)):
        truck = board.add_body(name=f"truck_{name}", pos=[s * c.wheelbase / 2, 0.0, -h])
        truck.add_joint(name=f"steer_{name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0],
                        range=[-0.5, 0.5], limited=True, damping=0.01, armature=1e-4)
        truck.add_joint(name=f"tilt_{name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1.0, 0.0, 0.0],
                        range=[-c.tilt_limit, c.tilt_limit], limited=True, stiffness=c.tilt_stiffness,
                        damping=c.tilt_damping, armature=1e-4)
        # the hanger: a bar along the axle, carrying the truck's mass
        truck.add_geom(name=f"truck_{name}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                       fromto=[0.0, -c.track / 2 + c.wheel_width, -c.truck_drop, 0.0, c.track / 2 - c.wheel_width,
                               -c.truck_drop],
                       size=[0.01, 0.0, 0.0], mass=c.truck_mass, contype=0, conaffinity=0,
                       rgba=[0.7, 0.7, 0.75, 1.0])
        for side, y in (("left", 1.0), ("right", -1.0)):
            wheel = truck.add_body(name=f"wheel_{name}_{side}", pos=[0.0, y * c.track / 2, -c.truck_drop])
            wheel.add_joint(name=f"wheel_{name}_{side}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0],
                            damping=c.wheel_damping, armature=1e-5)
            wheel.add_geom(name=f"wheel_{name}_{side}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                           size=[c.wheel_radius, c.wheel_width / 2, 0.0], quat=_quat_x(math.pi / 2),
                           mass=c.wheel_mass, friction=[c.wheel_friction, 0.005, 0.0001], condim=3,
                           rgba=[0.95, 0.9, 0.75, 1.0])
        # lean-to-steer: the deck leaning right is the truck tilting left relative to it (tilt joint < 0); the
        # front truck then steers right (steer < 0) and the rear one left, so the sign is +1 front, -1 rear
        spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=f"steer_{name}", name2=f"tilt_{name}",
                          data=steer_coefficients(c.rake_deg, s) + [0.0] * 7,
                          solref=[0.01, 1.0])  # stiffer than MuJoCo's default 0.02 s: a kingpin is rigid


def _quat_y(angle: float) -> list[float]:
    return [math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0]


def _quat_x(angle: float) -> list[float]:
    return [math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]



# ============================================================================ the task
BOARD_HINGES = tuple(f"{kind}_{t}" for t in TRUCKS for kind in ("steer", "tilt")) + tuple(
    f"wheel_{t}_{side}" for t in TRUCKS for side in ("left", "right"))


@dataclass
class BoardSpawnCfg:
    x: List[float] = MISSING
    y: List[float] = MISSING
    yaw_deg: float = MISSING


@dataclass
class BoardRandomCfg:
    mass_scale: List[float] = MISSING
    deck_friction: List[float] = MISSING
    tilt_stiffness_scale: List[float] = MISSING


@dataclass
class BoardTaskCfg(BoardCfg):
    spawn: BoardSpawnCfg = field(default_factory=BoardSpawnCfg)
    randomize: BoardRandomCfg = field(default_factory=BoardRandomCfg)


@dataclass
class SkateboardCfg(TaskCfg):
    success_mount_s: float = MISSING
    torso_body: str = MISSING
    sole_offset: List[float] = MISSING
    board: BoardTaskCfg = field(default_factory=BoardTaskCfg)


# ---------------------------------------------------------------------------- board state
def board_pos_w(s: SimState) -> torch.Tensor:
    """Board (deck) centre in the world, (N, 3)."""
    return mdp.object_pos_w(s, "board")


def board_quat_w(s: SimState) -> torch.Tensor:
    return mdp.object_quat_w(s, "board")


_torso = mdp.torso_pose


def board_in_torso(s: SimState) -> tuple[torch.Tensor, torch.Tensor]:
    """(board position (N, 3) m, board orientation (N, 4)) relative to the torso, in the torso frame."""
    return mdp.object_in_torso(s, "board")


def bolt_points(s: SimState) -> torch.Tensor:
    """World positions of the front and rear bolts (on the deck's top, above each truck), (N, 2, 3)."""
    off = s.extras["bolt_offsets"]  # (2, 3) in the board frame
    n = s.qpos.shape[0]
    q = board_quat_w(s).float()
    pts = [board_pos_w(s).float() + mu.quat_rotate(q, off[i].expand(n, 3)) for i in range(2)]
    return torch.stack(pts, dim=1)


# ---------------------------------------------------------------------------- observation terms
def obs_object_state(s: SimState) -> torch.Tensor:
    """Board position, 6-D rotation, linear and angular velocity in the torso frame (privileged), (N, 15)."""
    _, tq = _torso(s)
    rel, q = board_in_torso(s)
    a = s.extras["board_qvel_adr"]
    lin = mu.quat_rotate_inverse(tq, s.qvel[:, a : a + 3].float())
    ang_w = mu.quat_rotate(board_quat_w(s).float(), s.qvel[:, a + 3 : a + 6].float())  # body -> world
    return torch.cat([rel, rotation_6d(q), lin, mu.quat_rotate_inverse(tq, ang_w)], dim=-1)


def obs_board_pos(s: SimState) -> torch.Tensor:
    """Board centre in the torso frame (m), (N, 3): estimator target."""
    return board_in_torso(s)[0]


def obs_board_rot6d(s: SimState) -> torch.Tensor:
    """Board orientation in the torso frame as the 6-D representation, (N, 6): estimator target."""
    return rotation_6d(board_in_torso(s)[1])


def obs_feet_on_deck(s: SimState) -> torch.Tensor:
    """1 where a foot touches the deck (privileged), (N, 2)."""
    return s.extras["feet_on_deck"].float()


def obs_board_drift(s: SimState) -> torch.Tensor:
    """The board's horizontal displacement from where it was placed (m, world frame), (N, 2): what the
    board-displacement termination reads (privileged: critic only)."""
    return board_pos_w(s)[:, :2].float() - s.extras["board_spawn_xy"]


def obs_touch_state(s: SimState) -> torch.Tensor:
    """[touched yet, time left before the contact deadline (s, 0 once touched), time with neither foot on the
    floor nor on the board (s), the soles' slide over the deck (m/s)], (N, 4): what the contact-timing, foot-lift
    and slip terminations read (privileged: critic only; the elapsed time is `episode_time`)."""
    ex = s.extras
    touched = ~ex["first_touch_s"].isnan()
    left = (ex["contact_deadline_s"] - s.step.float() * s.dt).clamp_min(0.0).masked_fill(touched, 0.0)
    return torch.stack([touched.float(), left, ex["flight_s"], ex["deck_slip"]], dim=-1)


def edit_termination_references(env) -> None:
    """Change what the terminations measure against (the board's spawn point, the touch and flight timers):
    state no actor may observe, and the critic must."""
    ex = env.task.extras
    ex["board_spawn_xy"] += torch.tensor([0.05, -0.04])
    ex["first_touch_s"][0] = 0.3
    ex["flight_s"] += 0.02


def edit_board_pose_and_velocity(env) -> None:
    """Move and spin the board (what a blind actor must not observe directly)."""
    env.task.board.translate(delta=torch.tensor([0.1, -0.08]))
    env.task.board.set_velocity(lin=torch.tensor([0.5, 0.3, 0.0]), ang=torch.tensor([0.0, 0.0, 2.0]))


# ---------------------------------------------------------------------------- rewards
def rew_feet_on_bolts(s: SimState, std: float) -> torch.Tensor:
    """Mean over the two feet of exp(-d^2 / std^2), d the distance from a sole's centre to its bolt, for the
    better of the two foot-to-bolt assignments (either foot may go forward)."""
    soles, bolts = sole_points(s), bolt_points(s)
    k = lambda i, j: mu.exp_tracking(mu.l2(soles[:, i] - bolts[:, j]), std)  # noqa: E731
    return 0.5 * torch.maximum(k(0, 0) + k(1, 1), k(0, 1) + k(1, 0))


def rew_torso_over_board(s: SimState, std: float) -> torch.Tensor:
    """exp(-d^2 / std^2), d the horizontal distance from the torso to the deck's centre."""
    pos, _ = _torso(s)
    return mu.exp_tracking(mu.l2(pos[:, :2] - board_pos_w(s)[:, :2].float()), std)


def rew_feet_on_deck(s: SimState) -> torch.Tensor:
    """1 while both feet touch the deck and neither the floor; 0.5 for one foot on the deck."""
    on = s.extras["feet_on_deck"].float()
    return on.mean(-1) * (1.0 - 0.5 * (s.extras["feet_on_floor"].float().sum(-1) > 0).float() * (on.sum(-1) == 2))


def rew_deck_level(s: SimState) -> torch.Tensor:
    """Squared horizontal part of gravity in the board's frame: 0 when the deck is level."""
    g = mu.quat_rotate_inverse(board_quat_w(s).float(), torch.tensor([0.0, 0.0, -1.0]).expand(s.qpos.shape[0], 3))
    return mu.l2(g[:, :2])


# ---------------------------------------------------------------------------- terminations
def term_illegal_board_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the feet touches any part of the board (deck, trucks, wheels); a foot on a
    wheel or a truck is legal, as on the deck."""
    return s.contact_count["board_robot"] > sum(s.contact_count[f"boardall_{f}"] for f in s.extras["feet"])


def term_board_force(s: SimState, max_force: float) -> torch.Tensor:
    """A foot presses on the deck with more than `max_force` (N): a stamp, not a step."""
    return torch.stack([s.contact_force[f"board_{f}"] for f in s.extras["feet"]], -1).max(-1).values > float(max_force)


def term_board_displacement(s: SimState, max_distance: float) -> torch.Tensor:
    """The board's centre moved more than `max_distance` (m, horizontal) from where it was placed."""
    return (board_pos_w(s)[:, :2].float() - s.extras["board_spawn_xy"]).norm(dim=-1) > float(max_distance)


def term_board_slip(s: SimState, max_speed: float) -> torch.Tensor:
    """A sole slides over the deck faster than `max_speed` (m/s): its centre, in the board's frame, moved
    that fast across the deck's plane between two control steps on which it touched the deck (a foot that
    drags the board with it does not slide)."""
    return s.extras["deck_slip"] > float(max_speed)


def term_foot_lift(s: SimState, max_flight_s: float) -> torch.Tensor:
    """Both feet off the floor and off the board for more than `max_flight_s` (s): no jump onto the board (our
    reading of the paper's foot-lift constraint: one foot must always bear on something)."""
    return s.extras["flight_s"] > float(max_flight_s) + 1e-6


def term_contact_timing(s: SimState, max_first_touch_s: float) -> torch.Tensor:
    """No contact with the board `max_first_touch_s` (s) into the episode (our reading of the paper's
    contact-timing constraint: seeking must find the board early enough to leave time for the mount)."""
    return s.extras["first_touch_s"].isnan() & (s.step.float() * s.dt >= float(max_first_touch_s) - 1e-6)


def term_board_tilt(s: SimState, max_tilt_deg: float) -> torch.Tensor:
    """The deck tilted more than `max_tilt_deg` from level (flipped or standing on its edge)."""
    g = mu.quat_rotate_inverse(board_quat_w(s).float(), torch.tensor([0.0, 0.0, -1.0]).expand(s.qpos.shape[0], 3))
    return g[:, 2] > -math.cos(math.radians(float(max_tilt_deg)))


class SkateboardTask(ObjectTask):
    """Find the board by feel and mount it with both feet over the bolts; 12 s episodes."""

    name = "skateboard"
    Config = SkateboardCfg
    variants = ("privileged", "distilled", "blind_nose", "blind_se")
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
        from blinddex.robot import add_contact_sensor

        b = cfg["board"]
        add_board(spec, BoardCfg(**{k: v for k, v in b.items() if k in BoardCfg.__dataclass_fields__}))
        for foot in ("left_ankle_roll_link", "right_ankle_roll_link"):
            add_contact_sensor(spec, f"contact_board_{foot}", foot, other_body=BOARD_BODY)  # the deck only
            add_contact_sensor(spec, f"contact_boardall_{foot}", foot, other_body=BOARD_BODY,
                               other_subtree=True)  # deck, trucks, wheels
        add_contact_sensor(spec, "contact_board_robot", "pelvis", subtree=True, other_body=BOARD_BODY,
                           other_subtree=True)
        add_contact_sensor(spec, "contact_robot_floor", "pelvis", "floor", subtree=True)

    def __init__(self, env, cfg):
        import mujoco

        super().__init__(env, cfg)
        n, m = self.num_envs, env.model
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
            "bolt_offsets": torch.tensor([[float(b["wheelbase"]) / 2, 0.0, top], [-float(b["wheelbase"]) / 2, 0.0, top]]),
            "feet_on_deck": torch.zeros(n, 2, dtype=torch.bool),
            "feet_on_floor": torch.zeros(n, 2, dtype=torch.bool),
            "mount_run": torch.zeros(n),  # s with both feet on the deck, continuing
            "mount_time": torch.zeros(n),  # the longest such run this episode
            "flight_s": torch.zeros(n),  # s with neither foot on the floor nor on the board, continuing
            "soles_in_board": torch.zeros(n, 2, 3),  # the soles' centres in the board's frame, last step
            "deck_slip": torch.zeros(n),  # m/s, the faster sole's slide over the deck since the last step
            "board_spawn_xy": torch.zeros(n, 2),
            # the contact-timing termination's deadline (s; the episode's length when that termination is off)
            "contact_deadline_s": torch.tensor(float((cfg["terminations"].get("contact_timing") or
                                                      {"max_first_touch_s": cfg["episode_s"]})["max_first_touch_s"])),
        })
        self._stiffness = env.expanded("jnt_stiffness")
        self._nominal_mass = torch.as_tensor(m.body_mass[self.board_bodies]).clone()
        self._nominal_inertia = torch.as_tensor(m.body_inertia[self.board_bodies]).clone()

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
        """The board at rest on its wheels inside the spawn rectangle, yaw in range."""
        env, b = self.env, self.cfg["board"]
        k = len(ids)
        sp = b["spawn"]
        xy = torch.stack([self._uniform(k, sp["x"]), self._uniform(k, sp["y"])], dim=-1)
        yaw = self._uniform(k, [-math.radians(float(sp["yaw_deg"])), math.radians(float(sp["yaw_deg"]))])
        z = torch.full((k, 1), float(b["wheel_radius"]) + float(b["truck_drop"]) + float(b["thickness"]) / 2,
                       dtype=torch.float64)
        self.board.set_pose(ids, pos=torch.cat([xy, z], -1), quat=mu.yaw_quat(yaw))
        self.board.set_velocity(ids, lin=torch.zeros(3), ang=torch.zeros(3))
        env.reset_passive_joints(ids, BOARD_HINGES)
        ex = self.extras
        ex["board_spawn_xy"][ids] = xy.float()
        for key in ("feet_on_deck", "feet_on_floor"):
            ex[key][ids] = False
        for key in ("flight_s", "deck_slip"):
            ex[key][ids] = 0.0
        ex["mount_run"][ids] = 0.0
        ex["mount_time"][ids] = 0.0

    def post_physics(self, s: SimState) -> None:
        """Which feet are on the deck and the floor, the running and longest two-foot mount, first touch."""
        ex = self.extras
        on_deck = torch.stack([s.contact_count[f"board_{f}"] > 0 for f in ex["feet"]], -1)
        on_board = torch.stack([s.contact_count[f"boardall_{f}"] > 0 for f in ex["feet"]], -1)
        on_floor = torch.stack([s.contact_count[f] > 0 for f in ex["feet"]], -1)
        # the soles' slide over the deck: their move in the board's frame, in the deck's plane, while on it
        q = board_quat_w(s).float()[:, None].expand(-1, 2, 4)
        soles = mu.quat_rotate_inverse(q.reshape(-1, 4), (sole_points(s) - board_pos_w(s).float()[:, None]).reshape(-1, 3))
        soles = soles.reshape(-1, 2, 3)
        moved = (soles - ex["soles_in_board"])[..., :2].norm(dim=-1) / s.dt
        ex["deck_slip"] = torch.where(on_deck & ex["feet_on_deck"], moved, torch.zeros_like(moved)).max(-1).values
        ex["soles_in_board"] = soles
        ex["feet_on_deck"] = on_deck
        ex["feet_on_floor"] = on_floor
        airborne = ~(on_board | on_floor).any(-1)
        ex["flight_s"] = torch.where(airborne, ex["flight_s"] + s.dt, torch.zeros_like(ex["flight_s"]))
        self.track_touch(s, s.contact_count["board_robot"] > 0)
        both = on_deck.all(-1)
        ex["mount_run"] = torch.where(both, ex["mount_run"] + s.dt, torch.zeros_like(ex["mount_run"]))
        ex["mount_time"] = torch.maximum(ex["mount_time"], ex["mount_run"])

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
        ex = self.extras
        mount = ex["mount_time"][rows].clone()
        # a run of exactly 2 s is 100 control steps; the float sum of 0.02 s steps is compared with a margin
        return {"mount_time": mount, "success": (mount >= float(self.cfg["success_mount_s"]) - 1e-4).float(),
                "first_touch_s": ex["first_touch_s"][rows].clone()}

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
