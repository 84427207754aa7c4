"""Terminations softened during training (`curriculum.soft_terminations`): a penalty instead of an episode's end
for the first iterations, and/or a threshold ramped from a lenient value to the task's.

One entry per termination of the task, by name:

- `penalty` (reward per control step the condition holds, not scaled by dt) with `until_iteration` N: during
  training iterations 1..N the termination ends no episode; each step it holds adds `penalty` to the reward, as
  the reward part `soft/<name>` (logged as `episode/reward/soft/<name>`).
- `param`, `start_value` and `ramp_iterations: [start, full]`: the termination's parameter `param` is
  `start_value` before iteration `start` and moves linearly to the task's value at `full` (`events.ramp_scale`).

Outside training (evaluation, rendering: no iteration set) every termination is the task's, in full.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from blinddex.envs.events import parse_ramp, ramp_scale
from blinddex.errors import ConfigError

KEYS = ("penalty", "until_iteration", "param", "start_value", "ramp_iterations")
WHERE = "curriculum.soft_terminations"


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    return float(value)


@dataclass
class SoftTermination:
    """How one termination is softened (see the module's docstring)."""

    name: str
    penalty: float | None = None
    until_iteration: int | None = None
    param: str | None = None
    start_value: float = 0.0
    ramp: tuple[int, int] | None = None


def parse_soft_terminations(cfg: Mapping[str, Any] | None, terminations: Mapping[str, Mapping[str, Any]],
                            task: str) -> dict[str, SoftTermination]:
    """The softened terminations of `cfg` (name -> entry), checked against the task's active terminations
    (`terminations`: name -> its parameters); anything wrong is one ConfigError naming the valid choices."""
    out: dict[str, SoftTermination] = {}
    for name, entry in dict(cfg or {}).items():
        where = f"{WHERE}.{name}"
        if name not in terminations:
            raise ConfigError(f"{WHERE} names {name!r}, which is no termination of task {task!r} (its terminations: "
                              f"{', '.join(terminations) or 'none'})")
        if not isinstance(entry, Mapping) or not entry:
            raise ConfigError(f"{where} must be a mapping of {', '.join(KEYS)}, got {entry!r}")
        unknown = [k for k in entry if k not in KEYS]
        if unknown:
            raise ConfigError(f"{where} has no key {', '.join(map(repr, unknown))} (valid keys: {', '.join(KEYS)})")
        soft = SoftTermination(name)
        if ("penalty" in entry) != ("until_iteration" in entry):
            raise ConfigError(f"{where}: penalty and until_iteration go together (a penalty instead of the "
                              f"termination for iterations 1..until_iteration)")
        if "penalty" in entry:
            soft.penalty = _number(entry["penalty"], f"{where}.penalty")
            until = entry["until_iteration"]
            if isinstance(until, bool) or not isinstance(until, int) or until < 1:
                raise ConfigError(f"{where}.until_iteration must be an integer >= 1, got {until!r}")
            soft.until_iteration = until
        ramp_keys = [k for k in ("param", "start_value", "ramp_iterations") if k in entry]
        if ramp_keys and len(ramp_keys) != 3:
            raise ConfigError(f"{where}: param, start_value and ramp_iterations go together (the parameter moves "
                              f"from start_value to the task's value over ramp_iterations [start, full])")
        if ramp_keys:
            params = terminations[name]
            numeric = [k for k, v in params.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
            if entry["param"] not in numeric:
                raise ConfigError(f"{where}.param={entry['param']!r} is not a numeric parameter of termination "
                                  f"{name!r} (its numeric parameters: {', '.join(numeric) or 'none'})")
            soft.param = str(entry["param"])
            soft.start_value = _number(entry["start_value"], f"{where}.start_value")
            soft.ramp = parse_ramp(entry["ramp_iterations"], f"{where}.ramp_iterations")
        out[name] = soft
    return out


class SoftTerminations:
    """The softened terminations of one env and where training stands (`set_iteration`)."""

    def __init__(self, cfg: Mapping[str, Any] | None, terminations: list[tuple[str, Callable, dict[str, Any]]],
                 task: str):
        self.entries = parse_soft_terminations(cfg, {k: p for k, _, p in terminations}, task)
        self.iteration: int | None = None
        # the reward parts the penalties add (present whenever configured; 0 once the penalty phase is over)
        self.reward_names = tuple(f"soft/{k}" for k, e in self.entries.items() if e.penalty is not None)

    def set_iteration(self, iteration: int | None) -> None:
        """The training iteration the next steps belong to (None: not training, every termination in full)."""
        self.iteration = iteration

    def penalized(self, name: str) -> bool:
        """Termination `name` is a penalty instead of an episode's end now (its iterations 1..until_iteration)."""
        e = self.entries.get(name)
        return (e is not None and e.penalty is not None and self.iteration is not None
                and self.iteration <= e.until_iteration)

    def params(self, name: str, params: dict[str, Any]) -> dict[str, Any]:
        """Termination `name`'s parameters now: its ramped parameter between `start_value` and the task's value;
        the task's own dict unchanged without a ramp or at full strength."""
        e = self.entries.get(name)
        if e is None or e.param is None:
            return params
        c = ramp_scale(e.ramp, self.iteration)
        if c >= 1.0:
            return params
        full = float(params[e.param])
        return {**params, e.param: e.start_value + (full - e.start_value) * c}

    def curriculum(self) -> dict[str, float]:
        """`soft/<name>`: 1 while a termination is a penalty, else 0; `<name>.<param>`: its ramp's strength."""
        out: dict[str, float] = {}
        for name, e in self.entries.items():
            if e.penalty is not None:
                out[f"soft/{name}"] = float(self.penalized(name))
            if e.param is not None:
                out[f"{name}.{e.param}"] = ramp_scale(e.ramp, self.iteration)
        return out
