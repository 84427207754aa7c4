"""The shape the object tasks share: the robot stands, a free object (ball, board, case) is placed in front of
it, and the robot must find it by touch and do something with it.

`ObjectTask` holds what football, skateboard and suitcase repeat: the free object and its joint addresses, the
torso, the feet and the shared penalties' joint extras; the standing reset; first-touch tracking (the
`object_contact` flag that contact timing reads and `first_touch_s`); the privileged edits (what the
terminations measure from, and the object's pose for actors that do not read `object_state`); the training
harness (`curriculum.balance_assist`, envs/assist.py) and the spawn curriculum
(`curriculum.spawn_ramp_iterations`), which a subclass's `set_training_iteration`, `curriculum` and
`pre_physics` keep by calling super(). The term
functions and table builders below give every object task the same observation head, illegal ground contact,
reward tail and learning-curve panels, so that a task module keeps only its scene, its own terms and hooks.

This module lives beside `task.py`, not in `envs/tasks/`: every package there is a task.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import torch
from omegaconf import MISSING

from blinddex.envs import math_utils as mu
from blinddex.envs import mdp
from blinddex.envs.assist import BalanceAssist, parse_balance_assist
from blinddex.envs.events import parse_ramp, parse_spawn_ramp, ramp_scale, spawn_bounds_at
from blinddex.envs.state import NAN, SimState, TaskState, per_env
from blinddex.envs.task import Task, TaskCfg, Term

if TYPE_CHECKING:
    from blinddex.envs.core import BlindDexEnv


# ---------------------------------------------------------------------------- pose helpers
torso_pose = mdp.torso_pose  # (position, orientation) of extras["torso_body"]: the estimators' frame
object_in_torso = mdp.object_in_torso  # a free object's pose relative to the torso, in the torso frame


def body_point(s: SimState, body: int, offset: torch.Tensor) -> torch.Tensor:
    """World position (N, 3) of the point at `offset` (3,) in the frame of body `body` (a sole's or a hand
    plate's centre)."""
    return s.body_pos[:, body] + mu.quat_rotate(s.body_quat[:, body], offset.expand(s.qpos.shape[0], 3))


def sole_points(s: SimState) -> torch.Tensor:
    """World positions of the soles' centres of extras["feet_body"] (in robot.feet order), (N, 2, 3)."""
    ex = s.extras
    return torch.stack([body_point(s, b, ex["sole_offset"]) for b in ex["feet_body"]], dim=1)


# ---------------------------------------------------------------------------- shared terms
def obs_feet_contact(s: SimState) -> torch.Tensor:
    """1 where a foot touches the floor (privileged), (N, 2)."""
    return torch.stack([s.contact_count[f] > 0 for f in s.extras["feet"]], dim=-1).float()


def term_illegal_ground_contact(s: SimState) -> torch.Tensor:
    """A robot part other than the feet touches the floor."""
    return s.contact_count["robot_floor"] > sum(s.contact_count[f] for f in s.extras["feet"])


# ---------------------------------------------------------------------------- term tables
def object_obs_terms(object_state: Term, own: Mapping[str, Term]) -> dict[str, Term]:
    """The observation table of an object task: proprioception, the object's state (privileged), base velocity
    and height, feet contact, then the task's own terms (in that order)."""
    return {
        **mdp.PROPRIOCEPTION,
        "object_state": object_state,
        "base_lin_vel": mdp.obs_base_lin_vel,
        "base_height": mdp.obs_base_height,
        "feet_contact": obs_feet_contact,
        **own,
    }


def object_reward_terms(own: Mapping[str, Term]) -> dict[str, Term]:
    """The reward table of an object task: its own terms, the pose prior (`mdp.rew_joint_pose`, null in the
    yaml), then the balance and smoothness penalties, the termination penalty and the survival bonus (in that
    order)."""
    return {**own, "joint_pose": mdp.rew_joint_pose, **mdp.BALANCE_AND_SMOOTHNESS, "termination": mdp.rew_termination,
            "alive": mdp.rew_alive}


def object_plot_panels(own: tuple[tuple[str, str], ...], estimator: tuple[str, str]) -> tuple[tuple[str, str], ...]:
    """The learning-curve panels of an object task: reward, length and success, the task's own panels, why
    episodes ended, the estimator's error panel `estimator` and the learning rate."""
    return (
        ("mean_reward", "mean reward per step"),
        ("episode/length", "episode length (steps)"),
        ("episode/success", "success (fraction of finished episodes)"),
        *own,
        ("episode/ended_by/", "why episodes ended (fraction)"),
        estimator,
        ("lr_mean", "learning rate (mean over minibatches)"),
    )


# ---------------------------------------------------------------------------- the base class
@dataclass
class ObjectTaskState(TaskState):
    """What every object task remembers: whether the robot touches its object this step, and when it first did."""

    object_contact: torch.Tensor = per_env(dtype=torch.bool, fill=False)  # any robot part touches the object
    first_touch_s: torch.Tensor = per_env(fill=NAN)  # episode time of the first such contact (contact timing)


@dataclass
class ObjectTaskCfg(TaskCfg):
    balance_assist: Any = MISSING  # curriculum.balance_assist, or null (training only; envs/assist.py)


class ObjectTask(Task):
    """Base of the tasks with one free object in front of a standing robot. It has no `name`: the registry
    registers its subclasses only.

    A subclass sets `object_name` (the key prefix of the object's qpos / qvel addresses in `extras`, as
    `mdp.object_pos_w` reads them), `object_joint` (its free joint), `spawn_region` (its config key and the
    name of its spawn region, for the spawn curriculum), `termination_edit` and `object_edit`, and
    implements `place(ids)` (the object's reset) and `post_physics` (calling `track_touch`). Its memory is a
    subclass of `ObjectTaskState` (`State`)."""

    object_name: ClassVar[str]
    object_joint: ClassVar[str]
    # moves what the terminations measure from (start and spawn points, timers): critic-only state
    termination_edit: ClassVar[Callable[[BlindDexEnv], None]]
    # (name, edit): moves the object, which an actor that does not read `object_state` must not observe
    object_edit: ClassVar[tuple[str, Callable[[BlindDexEnv], None]]]
    State: ClassVar[type[ObjectTaskState]] = ObjectTaskState
    success_metrics = ("success",)
    changes_mass = True
    object_contact_key = "object_contact"
    estimate_unit = "cm"

    def __init__(self, env: BlindDexEnv, cfg: Mapping[str, Any]):
        super().__init__(env, cfg)
        self.object = env.free_joint(self.object_joint)
        self.extras = {
            f"{self.object_name}_qpos_adr": self.object.qpos_adr,
            f"{self.object_name}_qvel_adr": self.object.qvel_adr,
            "torso_body": self.body_id(cfg["torso_body"]),
            "feet": tuple(env.robot_cfg["feet"]),
            **mdp.joint_extras(env, cfg["soft_joint_limit"]),
        }
        mdp.check_joint_pose((cfg.get("rewards") or {}).get("joint_pose"), self.extras["joint_names"])
        self._mass = env.expanded("body_mass")
        self._inertia = env.expanded("body_inertia")
        self._friction = env.expanded("geom_friction")
        assist = parse_balance_assist(cfg.get("balance_assist"))
        self._assist = None if assist is None else BalanceAssist(env, assist)
        key, region = self.spawn_region
        self._spawn_ramp = parse_spawn_ramp(cfg[key]["spawn"], f"task.{key}.spawn", region)

    # the balance assist (`curriculum.balance_assist`, envs/assist.py) and the spawn curriculum are every object
    # task's; a subclass adds its own
    curricula: ClassVar[tuple[str, ...]] = ("balance_assist", "spawn_ramp_iterations")
    # (the task config's object key, what its spawn region is called): `task.<key>.spawn` holds x, y, optionally
    # yaw_deg, and the spawn curriculum's `first` and `ramp_iterations`
    spawn_region: ClassVar[tuple[str, str]]

    @classmethod
    def check_curricula(cls, curriculum) -> None:
        super().check_curricula(curriculum)
        parse_balance_assist(curriculum.get("balance_assist"))
        parse_ramp(curriculum.get("spawn_ramp_iterations"), "curriculum.spawn_ramp_iterations")

    def set_training_iteration(self, iteration: int | None) -> None:
        """The balance assist's strength: 1 before its ramp's `start`, falling linearly to 0 at `full`; 0 outside
        training. Spawn curriculum (`<key>.spawn.ramp_iterations`): the region shrunk toward `<key>.spawn.first`
        and the yaw range (if any) toward 0 by the ramp's strength (the object at `first`, unrotated, before
        `start`), both growing linearly to the configured ones at `full`; the full ones outside training. A
        subclass with curricula of its own extends this (calling it)."""
        if self._assist is not None:
            self._assist.set_iteration(iteration)
        spawn = self.cfg[self.spawn_region[0]]["spawn"]
        self._spawn_scale = c = ramp_scale(self._spawn_ramp, iteration)
        self._spawn_bounds = spawn_bounds_at(spawn, c)
        self._yaw_max_deg = float(spawn.get("yaw_deg", 0.0)) * c  # c <= 1; exactly the configured value at 1

    def curriculum(self) -> dict[str, float]:
        out = {} if self._assist is None else self._assist.curriculum()
        if self._spawn_ramp is not None:
            out[f"{self.spawn_region[0]}_spawn"] = self._spawn_scale
        return out

    def pre_physics(self, action: torch.Tensor) -> None:
        """The balance assist's wrench on the base for this control step (training only; none when off)."""
        if self._assist is not None:
            self._assist.apply()

    def point_at_reset(self, rows: torch.Tensor, body: int, offset: torch.Tensor) -> torch.Tensor:
        """`body_point` for rows `rows` from their last forwarded body poses (during a reset, before a `SimState`
        exists): (k, 3) in the world."""
        return self.env.body_positions(rows)[:, body] + mu.quat_rotate(
            self.env.body_quats(rows)[:, body], offset.expand(len(rows), 3))

    def body_id(self, name: str) -> int:
        import mujoco

        return mujoco.mj_name2id(self.env.model, mujoco.mjtObj.mjOBJ_BODY, name)

    @classmethod
    def privileged_edits(cls, variant):
        edits = {"termination_references": cls.termination_edit}
        if "object_state" not in variant["policy_terms"]:  # a privileged actor reads the object
            name, edit = cls.object_edit
            edits[name] = edit
        return edits

    def reset(self, ids: torch.Tensor) -> None:
        """Robot standing (heading +x, small joint noise), the task's memory reset (no touch yet), then the task
        places its object (`place`)."""
        init = self.cfg["init"]
        mdp.reset_joints_and_base_velocity(self.env, ids, init["joint_pos_noise"], init["base_vel_noise"])
        self.state.reset(ids)
        self.place(ids)

    def place(self, ids: torch.Tensor) -> None:
        """Write the object's initial state of simulations `ids` and record what the task measures from it (its
        memory is reset already)."""
        raise NotImplementedError

    def track_touch(self, s: SimState, touch: torch.Tensor) -> None:
        """Record this step's robot-object contact `touch` (N,) bool: `object_contact`, and `first_touch_s` (the
        episode time of the first contact)."""
        st = self.state
        st.object_contact = touch
        t = s.step.float() * s.dt
        st.first_touch_s = torch.where(touch & st.first_touch_s.isnan(), t, st.first_touch_s)
