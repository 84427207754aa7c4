"""Interval events (pushes, command redraws) and the ramps that phase curricula in during training.

A ramp `[start, full]` (training iterations) is off before `start` and rises linearly to full strength at `full`;
outside training (evaluation, rendering: no iteration set) everything is at full strength. The push curriculum
(an event's `ramp_iterations`) and the football spawn curriculum share these helpers.
"""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING, Any, Callable, Mapping

import torch

from blinddex.errors import ConfigError

if TYPE_CHECKING:
    from blinddex.envs.core import BlindDexEnv


def parse_ramp(ramp, where: str) -> tuple[int, int] | None:
    """A curriculum's `[start, full]` (None: no curriculum); anything else is one clear ConfigError."""
    if ramp is None:
        return None
    try:
        start, full = (int(x) for x in ramp)
        ok = 0 <= start <= full
    except (TypeError, ValueError):  # not a pair of integers (a number, a string, three values)
        ok = False
    if not ok:
        raise ConfigError(f"{where} must be [start, full] with 0 <= start <= full, got {ramp!r}")
    return start, full


def ramp_scale(ramp: tuple[int, int] | None, iteration: int | None) -> float:
    """A curriculum's strength at training iteration `iteration`: 0 before `start`, rising linearly to 1 at
    `full`; 1 without a curriculum or outside training (`iteration` None: evaluation, rendering)."""
    if ramp is None or iteration is None:
        return 1.0
    start, full = ramp
    return 1.0 if iteration >= full else (0.0 if iteration < start else (iteration - start + 1) / (full - start + 1))


def parse_ramped(entry, where: str, key: str, ok: Callable[[float], bool], what: str,
                 name: str) -> tuple[float, tuple[int, int]] | None:
    """A training curriculum `{key: value, ramp_iterations: [start, full]}` (or null: None) as (value, ramp);
    `ok(value)` says whether the value is valid, `what` describes a valid one, `name` the curriculum (for the hint
    that null switches it off); anything wrong is one ConfigError."""
    if entry is None:
        return None
    if not isinstance(entry, dict) or set(entry) != {key, "ramp_iterations"}:
        raise ConfigError(f"{where} must be {{{key}: ..., ramp_iterations: [start, full]}} or null, got {entry!r}")
    value = entry[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not ok(float(value)):
        raise ConfigError(f"{where}.{key} must be {what}, got {value!r}")
    if entry["ramp_iterations"] is None:  # parse_ramp's null means "no curriculum": here it would do nothing
        raise ConfigError(f"{where}.ramp_iterations must be [start, full], got null (to switch the {name} off, "
                          f"set {where}=null)")
    return float(value), parse_ramp(entry["ramp_iterations"], f"{where}.ramp_iterations")


def fading(parsed: tuple[float, tuple[int, int]] | None, iteration: int | None) -> float:
    """A curriculum's value at `iteration`: its full value before the ramp's start, falling linearly to 0 at
    `full`; 0 when it is off (None) or outside training (`ramp_scale` is 1 there)."""
    return 0.0 if parsed is None else parsed[0] * (1.0 - ramp_scale(parsed[1], iteration))


def parse_spawn_ramp(spawn, where: str, region: str) -> tuple[int, int] | None:
    """An object task's spawn curriculum (`<where>.ramp_iterations`, None: off); with one, `<where>.first` must be
    an (x, y) inside the spawn region's x and y ranges (`region` names it in the error)."""
    ramp = parse_ramp(spawn.get("ramp_iterations"), f"{where}.ramp_iterations")
    if ramp is not None:
        first = spawn.get("first")
        if first is None or len(first) != 2 or not all(
                float(lo) <= float(v) <= float(hi) for v, (lo, hi) in zip(first, (spawn["x"], spawn["y"]))):
            raise ConfigError(f"{where}.first must be an (x, y) inside the spawn {region} x {list(spawn['x'])}"
                              f" y {list(spawn['y'])} when a spawn curriculum is set, got {first}")
    return ramp


def spawn_bounds_at(spawn, scale: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """The x and y ranges of a spawn region shrunk toward its `first` point by a curriculum's strength `scale`
    (a point at 0); at 1, exactly the configured floats (no rounding through the scaling)."""
    if scale >= 1.0:
        return tuple(map(float, spawn["x"])), tuple(map(float, spawn["y"]))
    return tuple(tuple(float(f) + scale * (float(b) - float(f)) for b in bounds)
                 for f, bounds in zip(spawn["first"], (spawn["x"], spawn["y"])))


class IntervalEvent:
    """An event term run on the rows whose countdown (in control steps) reaches 0; re-armed from U[lo, hi] s.

    The countdown is ceil(T / dt) steps for an interval T drawn at reset and after each firing (an interval
    with lo == hi draws nothing).

    Curriculum (`ramp_iterations: [start, full]`, optional): during training the event is off before iteration
    `start` and its strength (`scale`, for terms that take one: the push's velocity) rises linearly to 1 at
    `full`. Outside training (evaluation, rendering: no iteration set) every event is at full strength."""

    def __init__(self, name: str, fn: Callable[..., None], interval_s, params: Mapping[str, Any], n: int, dt: float):
        lo, hi = (float(x) for x in interval_s)
        if not 0.0 < lo <= hi:
            raise ConfigError(f"events.{name}.interval_s must be [lo, hi] with 0 < lo <= hi, got {list(interval_s)}")
        params = dict(params)
        ramp = parse_ramp(params.pop("ramp_iterations", None), f"events.{name}.ramp_iterations")
        self.name, self.fn, self.lo, self.hi, self.params, self.dt = name, fn, lo, hi, params, dt
        self.ramp = ramp
        self.scale = 1.0
        self.takes_scale = "scale" in inspect.signature(fn).parameters
        self.remaining = torch.zeros(n, dtype=torch.long)

    def set_iteration(self, iteration: int | None) -> None:
        """The strength for training iteration `iteration` (None: not training, full strength)."""
        self.scale = ramp_scale(self.ramp, iteration)

    def arm(self, ids: torch.Tensor, generator: torch.Generator) -> None:
        if self.lo == self.hi:
            seconds = torch.full((len(ids),), self.lo, dtype=torch.float64)
        else:
            seconds = (self.lo + (self.hi - self.lo) * torch.rand(len(ids), generator=generator)).double()
        self.remaining[ids] = torch.ceil(seconds / self.dt - 1e-6).long().clamp_min(1)

    def tick(self, env: "BlindDexEnv") -> None:
        self.remaining -= 1
        due = (self.remaining <= 0).nonzero().squeeze(-1)
        if len(due):
            if self.scale > 0.0:
                self.fn(env, due, **self.params, **({"scale": self.scale} if self.takes_scale else {}))
            self.arm(due, env.generator)
