"""The Task base class: what one task defines on top of the robot, as term tables and a few hooks.

A task is one package in `blinddex/envs/tasks/<name>/` (found by `blinddex.envs.registry`: its scene, its episode
memory as a `TaskState`, its terms, its Task class) plus `conf/task/<name>.yaml`.
Term functions are pure and vectorized over the batch:

- observation terms   `fn(state) -> (N, d)`; a variant picks the actor's subset (`obs_terms`);
- reward terms        `fn(state, **params) -> (N,)`, weighted by `rewards.<name>.weight` (per second);
- termination terms   `fn(state, **params) -> (N,) bool`, params `terminations.<name>`; each ends an episode as a
                      failure and is reported per episode as `ended_by/<name>`;
- event terms         `fn(env, ids, **params)`, run every `events.<name>.interval_s` (uniform, per env) on the
                      rows that are due, before the physics (pushes, command changes).

Every term must have its entry in the yaml and every entry must name a term (`null` switches a termination or an
event off, weight 0 a reward), so a misspelled name is an error, never a silently missing term.

The task also says what generic code shows of it: its evaluation metrics (`eval_metrics`), learning-curve
panels (`plot_panels`), figure keys (`figure_keys`) and progress-line fields (`progress_keys`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Dict, List, Mapping, Optional

import torch
from omegaconf import MISSING

from blinddex.envs.state import SimState, TaskState
from blinddex.errors import ConfigError

if TYPE_CHECKING:  # for annotations only: the registry and the task classes load without the simulator
    import mujoco

    from blinddex.envs.core import BlindDexEnv

Term = Callable[..., torch.Tensor]


# ---------------------------------------------------------------------------- the config schema of every task
@dataclass
class InitCfg:
    joint_pos_noise: float = MISSING  # rad, uniform around q_default
    base_vel_noise: float = MISSING  # m/s and rad/s, uniform, all 6 base velocity components


@dataclass
class DomainRandomizationCfg:
    mass_scale: Optional[List[float]] = MISSING  # [lo, hi]; null: off
    friction: Optional[List[float]] = MISSING
    motor_strength: Optional[List[float]] = MISSING


@dataclass
class TaskCfg:
    """What every task's yaml holds; a task's `Config` subclass adds its own sections."""

    name: str = MISSING
    episode_s: float = MISSING
    train_episode_s: Optional[float] = MISSING  # training episodes' time-out; None: episode_s
    iterations: int = MISSING
    soft_joint_limit: float = MISSING
    init: InitCfg = field(default_factory=InitCfg)
    noise: Dict[str, float] = MISSING  # term -> half-width; the term names are checked
    domain_randomization: DomainRandomizationCfg = field(default_factory=DomainRandomizationCfg)
    rewards: Dict[str, Any] = MISSING  # term -> {weight, **params}; names checked by the env
    terminations: Dict[str, Any] = MISSING
    soft_terminations: Any = MISSING  # curriculum.soft_terminations: name -> entry (training only)
    events: Dict[str, Any] = field(default_factory=dict)


@dataclass
class Marker:
    """A shape drawn in renders: MuJoCo geom `kind` ("sphere", "box", ...), world position (N, 3), orientation
    (N, 3, 3) or None (upright), half-sizes (3,) as MuJoCo's geom size."""

    kind: str
    pos: torch.Tensor
    mat: torch.Tensor | None
    size: tuple[float, float, float]


class Task:
    """Base class of the tasks; subclasses fill the class attributes and override the hooks they need."""

    name: ClassVar[str]
    Config: ClassVar[type] = TaskCfg  # the schema of conf/task/<name>.yaml
    variants: ClassVar[tuple[str, ...]]  # the variant configs this task supports
    obs_terms: ClassVar[Mapping[str, Term]]
    privileged_terms: ClassVar[tuple[str, ...]]  # the critic's extra (newest-frame) state
    estimator_target_terms: ClassVar[tuple[str, ...]]
    # how estimator errors are reported per target term: term -> (metric name, scale from the term's units)
    estimator_units: ClassVar[Mapping[str, tuple[str, float]]] = {}
    reward_terms: ClassVar[Mapping[str, Term]]
    termination_terms: ClassVar[Mapping[str, Term]] = {}
    event_terms: ClassVar[Mapping[str, Callable[..., None]]] = {}
    metric_names: ClassVar[tuple[str, ...]] = ()  # per-step metrics, averaged over each episode
    episode_metric_names: ClassVar[tuple[str, ...]] = ()  # per-episode values from `episode_metrics`
    success_metrics: ClassVar[tuple[str, ...]] = ()  # episode metrics that a diverged simulation sets to 0
    changes_mass: ClassVar[bool] = False  # randomize() writes body masses or inertias (mj_setConst must follow)
    # the task's memory across an episode's steps (a `TaskState` subclass), allocated as `self.state`; None: none
    State: ClassVar[type[TaskState] | None] = None
    # a (N,) bool field of the task's state that is true while the robot touches its object (contact timing)
    object_contact_key: ClassVar[str | None] = None
    # rendering: the camera (tracking the pelvis, or fixed on `lookat`), and the unit of the estimate's error
    camera: ClassVar[Mapping[str, Any]] = {"distance": 2.6, "elevation": -15.0, "azimuth": 135.0}
    estimate_unit: ClassVar[str] = ""
    # what generic code shows: progress-line label -> metrics key; (metrics key, title) learning-curve panels
    # (a key ending in "/" plots every key with that prefix); the keys of the per-task learning figure
    progress_keys: ClassVar[Mapping[str, str]] = {}
    plot_panels: ClassVar[tuple[tuple[str, str], ...]] = ()
    figure_keys: ClassVar[tuple[str, ...]] = ("mean_reward", "episode/length", "estimator/err")

    def __init__(self, env: "BlindDexEnv", cfg: Mapping[str, Any]):
        self.env = env
        self.cfg = cfg
        self.num_envs = env.num_envs
        self.extras: dict[str, Any] = {}  # constants the terms read (body ids, addresses, masks)
        self.state: TaskState | None = self.State.allocate(self.num_envs) if self.State is not None else None

    def _uniform(self, k: int, bounds) -> torch.Tensor:
        """k float64 draws from U[bounds[0], bounds[1]] on the environment's generator (its reset randomness)."""
        lo, hi = float(bounds[0]), float(bounds[1])
        return lo + (hi - lo) * torch.rand(k, generator=self.env.generator, dtype=torch.float64)

    @classmethod
    def edit_spec(cls, spec: mujoco.MjSpec, cfg: Mapping[str, Any]) -> None:
        """Add the task's objects and sensors to the robot's spec (default: nothing)."""

    def randomize(self, ids: torch.Tensor) -> None:
        """Resample task-owned physics of simulations `ids` (object mass, friction, ...) at reset."""

    def reset(self, ids: torch.Tensor) -> None:
        """Write the initial state of simulations `ids` through the env's state API; resample task state."""
        raise NotImplementedError

    # the task-specific training curricula of conf/train.yaml this task reads (`check_curricula`)
    curricula: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def check_curricula(cls, curriculum: Mapping[str, Any]) -> None:
        """Refuse, before any run directory exists, a task-specific curriculum this task does not read (it would
        silently do nothing) or a bad entry of one it does."""
        from blinddex.envs.registry import all_tasks

        readers: dict[str, list[str]] = {}
        for task in all_tasks().values():
            for key in task.curricula:
                readers.setdefault(key, []).append(task.name)
        for key, names in readers.items():
            if curriculum.get(key) is not None and key not in cls.curricula:
                raise ConfigError(f"curriculum.{key}={curriculum[key]} does nothing for task={cls.name}: it is "
                                  f"{_listed(names)}'s; set it to null")

    def set_training_iteration(self, iteration: int | None) -> None:
        """The training iteration the next resets belong to, for the task's own curricula (None: not training,
        the task at full difficulty). Default: the task has none."""

    def curriculum(self) -> dict[str, float]:
        """The current strength of each of the task's curricula, by name (logged as `curriculum/<name>`)."""
        return {}

    def held_pose(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Reset rows that start away from q_default and the joint positions (k, nu) their PD targets (and the
        previous action) hold until the policy's first action; None (default): every row targets q_default."""
        return None

    def after_reset(self, ids: torch.Tensor) -> None:
        """Read derived quantities (body poses) of the reset rows once their state has been forwarded."""

    def pre_physics(self, action: torch.Tensor) -> None:
        """Task state changed before the physics steps of one control step (after the interval events)."""

    def post_physics(self, state: SimState) -> None:
        """Advance task state that depends on the new physics state (contacts, timers), before rewards."""

    @classmethod
    def privileged_edits(cls, variant: Mapping[str, Any]) -> dict[str, Callable[["BlindDexEnv"], None]]:
        """Edits of simulator state that the variant's actor must not observe, by name.

        The leakage test applies each one to a live environment, keeping the joint states, and requires the
        `policy` observation to stay bit-identical (and the critic to change).
        """
        return {}

    def estimate_marker(self, state: SimState, estimate: torch.Tensor) -> list[Marker]:
        """How to draw the estimator's output in the world (render.py draws row 0 translucent green): a list of
        `Marker`s, empty when there is nothing to draw."""
        return []

    def step_metrics(self, state: SimState) -> dict[str, torch.Tensor]:
        """Per-step task metrics (N,), averaged over each episode by the environment."""
        return {}

    def episode_metrics(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-episode values (len(rows),) of the episodes ending now in `rows`, read before they reset
        (keys: `episode_metric_names`)."""
        return {}

    @classmethod
    def extra_estimate_errors(cls, estimate: torch.Tensor, target: torch.Tensor,
                              layout: Mapping[str, slice]) -> dict[str, torch.Tensor]:
        """Per-step estimation errors (N,) beyond each target group's Euclidean error (evaluation averages
        them over each episode as `est_err/<name>`): e.g. a rotation's angle. None by default."""
        return {}

    @classmethod
    def eval_metrics(cls, episodes: Mapping[str, torch.Tensor]) -> dict[str, float]:
        """The paper's metrics of this task from per-episode values (evaluation adds the generic ones)."""
        return {}


def _listed(names) -> str:
    """'a', 'a and b', 'a, b and c'."""
    names = list(names)
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"
