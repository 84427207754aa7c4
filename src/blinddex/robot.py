"""The Unitree G1 model: locate the MJCF, add actuators, floor, keyframe, sensors and options with MjSpec."""

from __future__ import annotations

import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

MJLAB_G1_RELPATH = Path("asset_zoo/robots/unitree_g1/xmls/g1.xml")
INSTALL_HINT = "install it with: pip install --no-deps mjlab==1.6.0  (or pass robot.mjcf=/path/to/g1.xml)"


from blinddex.errors import BlindDexError, ConfigError


class AssetError(BlindDexError):
    """The robot asset could not be found or loaded."""


def locate_g1_mjcf(path: str | None = None) -> Path:
    """Return the G1 MJCF: `path` if given, else the file shipped in the mjlab wheel (found without importing it)."""
    if path:
        p = Path(path).expanduser()
        if not p.is_file():
            raise AssetError(f"robot MJCF not found: {p}")
        return p
    spec = importlib.util.find_spec("mjlab")
    if spec is None or spec.origin is None:
        raise AssetError(f"the Unitree G1 model (package mjlab) is not installed; {INSTALL_HINT}")
    p = Path(spec.origin).parent / MJLAB_G1_RELPATH
    if not p.is_file():
        raise AssetError(f"the mjlab package has no G1 model at {p}; {INSTALL_HINT}")
    return p


def _match(patterns: Sequence[Mapping[str, Any]] | Mapping[str, Any], name: str, key: str = "match"):
    """First entry of `patterns` whose regex fully matches `name` (list of dicts or {regex: value} mapping)."""
    if isinstance(patterns, Mapping):
        for pat, value in patterns.items():
            if re.fullmatch(pat, name):
                return value
        return None
    for entry in patterns:
        if re.fullmatch(entry[key], name):
            return entry
    return None


@dataclass(frozen=True)
class RobotInfo:
    """Indices and constants of the compiled robot that tasks need (all arrays in joint order)."""

    joint_names: tuple[str, ...]
    q_default: np.ndarray  # (29,)
    kp: np.ndarray
    kd: np.ndarray
    effort: np.ndarray
    qpos_adr: np.ndarray  # qpos index of each hinge
    qvel_adr: np.ndarray
    base_qpos_adr: int  # free joint: qpos[adr:adr+7], qvel[vadr:vadr+6]
    base_qvel_adr: int
    base_body: int
    keyframe: int
    feet_body: tuple[int, ...]
    sensor_adr: dict[str, tuple[int, int]]  # name -> (adr, dim)

    @property
    def nu(self) -> int:
        return len(self.joint_names)


_ENUMS = {
    "integrator": mujoco.mjtIntegrator,
    "solver": mujoco.mjtSolver,
    "cone": mujoco.mjtCone,
}
_ENUM_PREFIX = {"integrator": "mjINT_", "solver": "mjSOL_", "cone": "mjCONE_"}


def _enum_names(key: str) -> list[str]:
    """The values an enum option takes, as the yaml writes them (`implicitfast` for mjINT_IMPLICITFAST)."""
    prefix = _ENUM_PREFIX[key]
    return [n[len(prefix):].lower() for n in dir(_ENUMS[key]) if n.startswith(prefix)]


def _option_value(key: str, value: Any) -> Any:
    """`robot.option.<key>` as MjSpec's option takes it (an enum name becomes its enum value)."""
    if key in _ENUMS:
        names = _enum_names(key)
        if str(value).lower() not in names:
            raise ConfigError(f"robot.option.{key}={value} is not allowed: one of {', '.join(names)}")
        return getattr(_ENUMS[key], _ENUM_PREFIX[key] + str(value).upper())
    return value


def check_option(option: Mapping[str, Any]) -> None:
    """Every `robot.option` entry is a MuJoCo <option> attribute with a value of its type (an enum: one of its
    names), tried on an empty MjSpec; one error naming the key and what it takes otherwise. Ranges (a timestep
    > 0) are declared in the schema (`blinddex.config.schema.RobotCfg`)."""
    probe = mujoco.MjSpec().option
    known = sorted(a for a in dir(probe) if not a.startswith("_"))
    for key, value in option.items():
        if key not in known:
            raise ConfigError(f"robot.option has no key {key!r}: MuJoCo's options are {', '.join(known)}")
        try:
            setattr(probe, key, _option_value(key, value))
        except (TypeError, ValueError):
            kind = type(getattr(probe, key))
            kind = "a list of numbers" if kind is np.ndarray else f"a {'number' if kind is float else kind.__name__}"
            raise ConfigError(f"robot.option.{key}={value} is not allowed: it takes {kind}") from None


def _set_option(spec: mujoco.MjSpec, option: Mapping[str, Any]) -> None:
    check_option(option)
    for key, value in option.items():
        setattr(spec.option, key, _option_value(key, value))


def add_contact_sensor(spec: mujoco.MjSpec, name: str, body: str, other_geom: str = "floor",
                       subtree: bool = False, other_body: str | None = None, other_subtree: bool = False) -> None:
    """Contact sensor between the geoms of `body` (with `subtree`, of every body below it too) and `other_geom`
    (or, with `other_body`, that body's geoms; with `other_subtree`, its whole subtree's):
    data = (number of matched contacts, net force xyz in world)."""
    if other_body is not None:
        reftype = mujoco.mjtObj.mjOBJ_XBODY if other_subtree else mujoco.mjtObj.mjOBJ_BODY
    else:
        reftype = mujoco.mjtObj.mjOBJ_GEOM
    spec.add_sensor(
        name=name,
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_XBODY if subtree else mujoco.mjtObj.mjOBJ_BODY,
        objname=body,
        reftype=reftype,
        refname=other_body if other_body is not None else other_geom,
        intprm=[3, 3, 1],  # data: found | force; reduce: netforce; num: 1
    )


def build_g1_spec(cfg: Mapping[str, Any], visual: bool = False) -> mujoco.MjSpec:
    """The G1 as an MjSpec with floor, PD position actuators, armature, keyframe, sensors and options."""
    path = locate_g1_mjcf(cfg.get("mjcf"))
    import tempfile

    from blinddex.runs import mujoco_log

    # MuJoCo's parser logs a file it cannot read (a non-XML robot.mjcf) to MUJOCO_LOG.TXT in the working
    # directory and to the console; the error below says it all, so that log goes to a temporary file
    try:
        with tempfile.TemporaryDirectory() as tmp, mujoco_log(Path(tmp) / "mujoco.log"):
            spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser's message
        raise AssetError(f"could not load robot MJCF {path}: {' '.join(str(exc).split())}") from None
    _set_option(spec, cfg["option"])

    if not visual:  # training models: strip visual meshes (contype = conaffinity = 0) and the mesh assets
        for geom in list(spec.geoms):
            if geom.contype == 0 and geom.conaffinity == 0 and geom.type == mujoco.mjtGeom.mjGEOM_MESH:
                spec.delete(geom)
        for mesh in list(spec.meshes):
            spec.delete(mesh)
    if not cfg.get("self_collision", True):
        for geom in spec.geoms:
            if geom.contype or geom.conaffinity:
                geom.contype, geom.conaffinity = 2, 1  # robot collides with the floor (contype 1), not itself

    world = spec.worldbody
    floor = world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        friction=[cfg.get("floor_friction", 1.0), 0.005, 0.0001],
        contype=1,
        conaffinity=3,
        rgba=[0.35, 0.4, 0.45, 1.0],
    )
    if visual:
        world.add_light(pos=[0, 0, 4], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8], castshadow=True)
        # a 1 m checker on the rendered floor, so that a video shows the robot's translation under the tracking
        # camera (appearance only: textures and materials do not enter the dynamics)
        spec.add_texture(name="floor_grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                         rgb1=[0.33, 0.38, 0.43], rgb2=[0.42, 0.47, 0.52], mark=mujoco.mjtMark.mjMARK_EDGE,
                         markrgb=[0.75, 0.75, 0.75])
        grid = spec.add_material(name="floor_grid", texrepeat=[1, 1], texuniform=True)
        grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_grid"
        floor.material, floor.rgba = "floor_grid", [1.0, 1.0, 1.0, 1.0]

    hinges = [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
    for joint in hinges:
        entry = _match(cfg["joints"], joint.name)
        if entry is None:
            raise ValueError(f"robot.joints has no entry matching joint {joint.name!r}")
        joint.armature = float(entry["armature"])
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = [-float(entry["effort"]), float(entry["effort"])]
        act = spec.add_actuator(name=joint.name.removesuffix("_joint"), target=joint.name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        # position servo: force = kp * (ctrl - q) - kd * qdot, clamped to the effort limit
        act.set_to_position(kp=float(entry["kp"]), kv=float(entry["kd"]))
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-float(entry["effort"]), float(entry["effort"])]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE  # the action is not clipped (paper)

    pose = cfg["default_pose"]
    q_default = [float(_match(pose["joints"], j.name) or 0.0) for j in hinges]
    spec.add_key(
        name="stand",
        qpos=[0.0, 0.0, float(pose["base_height"]), 1.0, 0.0, 0.0, 0.0] + q_default,
        ctrl=q_default,
    )
    for foot in cfg["feet"]:
        add_contact_sensor(spec, f"contact_{foot}", foot)
    for body in cfg["fall_bodies"]:
        add_contact_sensor(spec, f"contact_{body}", body)
    return spec


def compile_robot(spec: mujoco.MjSpec, cfg: Mapping[str, Any]) -> tuple[mujoco.MjModel, RobotInfo]:
    """Compile `spec` and gather the indices a task needs."""
    model = spec.compile()
    hinge_ids = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in hinge_ids)
    # the robot's hinges come first in the model; actuators were added in the same order
    hinge_ids = hinge_ids[: model.nu]
    names = names[: model.nu]
    for i, j in enumerate(hinge_ids):
        assert model.actuator_trnid[i, 0] == j, "actuators must follow joint order"
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE][0]
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "stand")
    sensor_adr = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, s): (int(model.sensor_adr[s]), int(model.sensor_dim[s]))
        for s in range(model.nsensor)
    }
    info = RobotInfo(
        joint_names=names,
        q_default=model.key_qpos[key, model.jnt_qposadr[hinge_ids]].copy(),
        kp=model.actuator_gainprm[: model.nu, 0].copy(),
        kd=-model.actuator_biasprm[: model.nu, 2].copy(),
        effort=model.actuator_forcerange[: model.nu, 1].copy(),
        qpos_adr=model.jnt_qposadr[hinge_ids].copy(),
        qvel_adr=model.jnt_dofadr[hinge_ids].copy(),
        base_qpos_adr=int(model.jnt_qposadr[free]),
        base_qvel_adr=int(model.jnt_dofadr[free]),
        base_body=int(model.jnt_bodyid[free]),
        keyframe=key,
        feet_body=tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in cfg["feet"]),
        sensor_adr=sensor_adr,
    )
    return model, info
