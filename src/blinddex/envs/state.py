"""SimState: the batch state every term function reads (refreshed after each control step and reset).

This module imports nothing from the rest of blinddex, so term functions, tasks and tests can all use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import torch


@dataclass
class SimState:
    """float32 tensors of the current batch state, refreshed after every control step (and reset)."""

    base_pos: torch.Tensor  # (N, 3) world
    base_quat: torch.Tensor  # (N, 4) world, (w, x, y, z)
    base_lin_vel_w: torch.Tensor  # (N, 3) world
    base_lin_vel_b: torch.Tensor  # (N, 3) pelvis frame
    base_ang_vel_b: torch.Tensor  # (N, 3) pelvis frame = the pelvis IMU's gyro
    projected_gravity: torch.Tensor  # (N, 3) pelvis frame
    q: torch.Tensor  # (N, 29) joint positions
    qd: torch.Tensor  # (N, 29) joint velocities
    q_rel: torch.Tensor  # (N, 29) q - q_default
    qd_prev: torch.Tensor  # (N, 29) joint velocities one control step earlier
    torque: torch.Tensor  # (N, 29) actuator forces of the last physics substep
    action: torch.Tensor  # (N, 29) a_t, the action just applied
    prev_action: torch.Tensor  # (N, 29) a_{t-1}
    contact_force: dict[str, torch.Tensor]  # contact sensor name -> (N,) |net contact force| (last substep)
    contact_count: dict[str, torch.Tensor]  # contact sensor name -> (N,) number of matched contacts (last substep)
    body_pos: torch.Tensor  # (N, nbody, 3) world positions of the body frames (current)
    body_quat: torch.Tensor  # (N, nbody, 4) world orientations of the body frames (current)
    qpos: torch.Tensor  # (N, nq) the whole position state (objects' free joints included)
    qvel: torch.Tensor  # (N, nv)
    step: torch.Tensor  # (N,) control steps since the episode started
    dt: float  # control period (s)
    extras: dict[str, Any] = field(default_factory=dict)  # the task's constants (body ids, addresses, masks)
    task_state: Any = None  # the task's memory (a `TaskState`: commands, timers, start points), or None


def per_env(*shape: int, dtype: torch.dtype = torch.float32, fill: float | bool = 0.0, reset: bool = True) -> Any:
    """A field of a `TaskState`: one tensor (num_envs, *shape) of `dtype`, filled with `fill` when allocated and,
    with `reset`, in the rows of every environment that resets (`math.nan` for a time not reached yet)."""
    return field(default=None, metadata={"shape": shape, "dtype": dtype, "fill": fill, "reset": reset})


NAN = math.nan


@dataclass
class TaskState:
    """A task's memory across the control steps of an episode (start points, timers, first touches), as typed
    per-environment tensors: a subclass declares each with `per_env`. `allocate(n)` builds it; `reset(ids)`
    writes every resettable field's fill into rows `ids` (a task's reset then records what it measures, as a
    spawn point). A term reads it as `state.task_state.<field>`."""

    @classmethod
    def allocate(cls, num_envs: int) -> TaskState:
        return cls(**{f.name: torch.full((num_envs, *f.metadata["shape"]), f.metadata["fill"], dtype=f.metadata["dtype"])
                      for f in fields(cls)})

    def reset(self, ids: torch.Tensor) -> None:
        for f in fields(self):
            if f.metadata["reset"]:
                getattr(self, f.name)[ids] = f.metadata["fill"]
