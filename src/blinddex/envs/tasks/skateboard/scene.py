"""Skateboard's scene: the board (written here with `mujoco.MjSpec`, no asset to download; a free body `board`,
the deck, with two trucks and four passive wheels) and the contact sensors the task's terms read.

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
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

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


# the board's hinges (steer and tilt of each truck, the four wheels): the reset puts them back to zero
BOARD_HINGES = tuple(f"{kind}_{t}" for t in TRUCKS for kind in ("steer", "tilt")) + tuple(
    f"wheel_{t}_{side}" for t in TRUCKS for side in ("left", "right"))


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


def add_board_and_sensors(spec: mujoco.MjSpec, cfg: Mapping[str, Any]) -> None:
    """Add the board (a free body; reset places it) and the contact sensors: each foot and the deck, each foot
    and any part of the board, the whole robot and the whole board, the whole robot and the floor."""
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
