"""Football's scene: a size-5 ball (a free body; the reset places it) and the contact sensors its terms read."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

if TYPE_CHECKING:  # the simulator is imported where a scene is built, so the task registry loads without it
    import mujoco

BALL_BODY, BALL_GEOM, BALL_JOINT = "ball", "ball", "ball_joint"


def add_ball(spec: mujoco.MjSpec, cfg: Mapping[str, Any]) -> None:
    """Add the ball (a free body at the origin; reset places it) and the contact sensors: the kicking foot and
    the ball, the whole robot and the ball, the whole robot and the floor."""
    import mujoco
    from blinddex.robot import add_contact_sensor

    b = cfg["ball"]
    r = float(b["radius"])
    body = spec.worldbody.add_body(name=BALL_BODY, pos=[0.0, 0.0, r])
    body.add_freejoint(name=BALL_JOINT)
    body.add_geom(
        name=BALL_GEOM,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[r, 0.0, 0.0],
        mass=float(sum(b["mass"]) / 2.0),
        typeinertia=mujoco.mjtGeomInertia.mjINERTIA_SHELL,  # a hollow ball: I = 2/3 m r^2
        condim=6,  # sliding, torsional and rolling friction
        priority=1,  # the ball's friction and solref govern all of its contacts
        friction=[float(sum(b["friction"]) / 2.0), float(b["torsional_friction"]),
                  float(sum(b["rolling_friction"]) / 2.0)],
        solref=[float(b["solref_timeconst"]), float(sum(b["dampratio"]) / 2.0)],
        contype=1,
        conaffinity=3,
        rgba=[0.85, 0.1, 0.1, 1.0],  # the paper draws the true ball red
    )
    add_contact_sensor(spec, "contact_ball_kick_foot", cfg["kick_foot"], BALL_GEOM)
    add_contact_sensor(spec, "contact_ball_robot", "pelvis", BALL_GEOM, subtree=True)
    add_contact_sensor(spec, "contact_robot_floor", "pelvis", "floor", subtree=True)
