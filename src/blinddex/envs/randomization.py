"""Domain randomization of the robot: per-simulation link masses (with their inertias), friction and motor
strength, drawn again at every reset (`task.domain_randomization`; a null entry is off).

The motor strength scales each actuator's whole PD force (its gain and both bias terms), so the position servo
stays a servo. The +VS variants scale the same parameters every control step by their stiffness action
(`set_stiffness`), on top of the strength drawn at reset. A task's own physics (an object's mass, friction) is
randomized by the task (`Task.randomize`).
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import torch


class DomainRandomization:
    """The robot's randomized physics for N simulations of `model`.

    `expanded(field)` returns the live (N, ...) per-simulation view of a model field (the env's, shared with the
    task's randomization); `generator` is the env's random stream (draws are made in a fixed order: masses,
    friction, motor strength)."""

    def __init__(self, cfg: Mapping[str, Any] | None, model, num_envs: int,
                 expanded: Callable[[str], torch.Tensor], generator: torch.Generator):
        self.cfg = dict(cfg or {})
        self.model, self.generator, self._expanded = model, generator, expanded
        self.nominal_mass = torch.as_tensor(model.body_mass.copy())
        self.nominal_inertia = torch.as_tensor(model.body_inertia.copy())
        self.nominal_gain = torch.as_tensor(model.actuator_gainprm[:, 0].copy())
        self.nominal_bias = torch.as_tensor(model.actuator_biasprm[:, :3].copy())
        on_mass = bool(self.cfg.get("mass_scale"))
        self.body_mass = expanded("body_mass") if on_mass else None
        self.body_inertia = expanded("body_inertia") if on_mass else None
        self.geom_friction = expanded("geom_friction") if self.cfg.get("friction") else None
        self.strength = torch.ones(num_envs, model.nu, dtype=torch.float64)  # motor strength per env
        self.gain = self.bias = None
        if self.cfg.get("motor_strength"):
            self.use_gains()

    @property
    def changes_mass(self) -> bool:
        """Whether a reset changes link masses (the simulations' constants must then be recomputed)."""
        return self.body_mass is not None

    def use_gains(self) -> None:
        """Make the actuator gains per-simulation (motor strength, +VS)."""
        if self.gain is None:
            self.gain = self._expanded("actuator_gainprm")
            self.bias = self._expanded("actuator_biasprm")

    def _uniform(self, shape: tuple[int, ...], low: float, high: float) -> torch.Tensor:
        return low + (high - low) * torch.rand(shape, generator=self.generator, dtype=torch.float64)

    def sample(self, ids: torch.Tensor) -> None:
        """Draw the physics of rows `ids`."""
        k, cfg = len(ids), self.cfg
        if self.body_mass is not None:
            lo, hi = cfg["mass_scale"]
            scale = self._uniform((k, self.model.nbody), lo, hi)
            self.body_mass[ids] = self.nominal_mass * scale
            # a link scaled in mass keeps its shape: its principal inertia scales with it (I = m * r^2)
            self.body_inertia[ids] = self.nominal_inertia * scale[..., None]
        if self.geom_friction is not None:
            lo, hi = cfg["friction"]  # one coefficient per env for every geom (MuJoCo combines by max)
            self.geom_friction[ids, :, 0] = self._uniform((k, 1), lo, hi)
        if cfg.get("motor_strength"):
            lo, hi = cfg["motor_strength"]
            self.strength[ids] = self._uniform((k, self.model.nu), lo, hi)
        if self.gain is not None:
            self._set_gains(ids, self.strength[ids])

    def set_stiffness(self, alpha: torch.Tensor) -> None:
        """+VS: every row's actuators at alpha (N, nu) in (0, 1] times their (randomized) PD gains: the force
        becomes alpha * [Kp (q_des - q) - Kd qd], then clamped to the effort limit."""
        self._set_gains(slice(None), self.strength * alpha.double())

    def _set_gains(self, rows, scale: torch.Tensor) -> None:
        self.gain[rows, :, 0] = self.nominal_gain * scale
        self.bias[rows, :, 1:3] = self.nominal_bias[:, 1:3] * scale[..., None]
