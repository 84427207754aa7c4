"""Task base class and registry: one task = one module + one config file, found by name."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, ClassVar, Mapping

import mujoco
import torch

from blinddex.errors import ConfigError

if TYPE_CHECKING:
    from blinddex.envs.base import BlindDexEnv, SimState

TASKS: dict[str, type["Task"]] = {}

Term = Callable[..., torch.Tensor]


def register(cls: type["Task"]) -> type["Task"]:
    """Class decorator adding a task to the registry under `cls.name`."""
    TASKS[cls.name] = cls
    return cls


def get_task(name: str) -> type["Task"]:
    """The task class called `name`; an unknown name lists the known ones."""
    import blinddex.envs.football  # noqa: F401  (registers the tasks)
    import blinddex.envs.locomotion  # noqa: F401,F811

    if name not in TASKS:
        raise ConfigError(f"unknown task {name!r}; valid tasks: {', '.join(sorted(TASKS))}")
    return TASKS[name]


class Task:
    """What a task defines on top of the robot. Terms are pure functions `(state, **params) -> Tensor`.

    - `obs_terms`: every observation term the task can provide, name -> fn(state) -> (N, d);
      a variant picks the actor's subset, the critic reads the actor's terms plus `privileged_terms`.
    - `reward_terms`: name -> fn(state, **params) -> (N,), weighted by `cfg.rewards.<name>.weight`.
    - `estimator_target_terms`: the state the proprioceptive estimator regresses.
    """

    name: ClassVar[str]
    variants: ClassVar[tuple[str, ...]]
    obs_terms: ClassVar[Mapping[str, Term]]
    privileged_terms: ClassVar[tuple[str, ...]]
    estimator_target_terms: ClassVar[tuple[str, ...]]
    # how estimator errors are reported per target term: term -> (metric name, scale from the term's units)
    estimator_units: ClassVar[Mapping[str, tuple[str, float]]] = {}
    reward_terms: ClassVar[Mapping[str, Term]]
    metric_names: ClassVar[tuple[str, ...]] = ()
    episode_metric_names: ClassVar[tuple[str, ...]] = ()
    changes_mass: ClassVar[bool] = False  # randomize() writes body masses or inertias (mj_setConst must follow)
    # a (N,) bool in `extras` that is true while the robot touches the task's object (for contact timing)
    object_contact_key: ClassVar[str | None] = None
    # rendering: the camera (tracking the pelvis, or fixed on `lookat`), and the unit of the estimate's error
    camera: ClassVar[Mapping[str, float]] = {"distance": 2.6, "elevation": -15.0, "azimuth": 135.0}
    estimate_unit: ClassVar[str] = ""

    def __init__(self, env: "BlindDexEnv", cfg: Mapping[str, Any]):
        self.env = env
        self.cfg = cfg
        self.num_envs = env.num_envs

    @classmethod
    def edit_spec(cls, spec: mujoco.MjSpec, cfg: Mapping[str, Any]) -> None:
        """Add the task's objects and sensors to the robot's spec (default: nothing)."""

    def randomize(self, ids: torch.Tensor) -> None:
        """Resample task-owned physics of simulations `ids` (object mass, friction, ...) at reset."""

    def reset(self, ids: torch.Tensor) -> None:
        """Write the initial state of simulations `ids` into the state views and resample task state."""
        raise NotImplementedError

    def after_reset(self, ids: torch.Tensor) -> None:
        """Read derived quantities (body poses) of the reset rows once their state has been forwarded."""

    def pre_physics(self, action: torch.Tensor) -> None:
        """Events applied before the physics steps of one control step (pushes, command changes)."""

    def post_physics(self, state: "SimState") -> None:
        """Advance task state that depends on the new physics state (contacts, timers), before rewards."""

    def terminations(self, state: "SimState") -> torch.Tensor:
        """(N,) bool: the episode ended by failure (no bootstrapping)."""
        raise NotImplementedError

    @classmethod
    def privileged_edits(cls, variant: Mapping[str, Any]) -> dict[str, Callable[["BlindDexEnv"], None]]:
        """Edits of simulator state (qpos / qvel rows) that the variant's actor must not observe, by name.

        The leakage test applies each one to a live environment, keeping the joint states, and requires the
        `policy` observation to stay bit-identical (and the critic to change).
        """
        return {}

    def estimate_marker(self, state: "SimState", estimate: torch.Tensor) -> tuple[torch.Tensor, float] | None:
        """Where to draw the estimator's output in the world, ((N, 3), radius), or None (nothing to draw)."""
        return None

    def step_metrics(self, state: "SimState") -> dict[str, torch.Tensor]:
        """Per-step task metrics (N,), averaged over each episode by the environment."""
        return {}

    def episode_metrics(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-episode values (len(rows),) of the episodes ending now in `rows`, read before they reset
        (keys: `episode_metric_names`)."""
        return {}
