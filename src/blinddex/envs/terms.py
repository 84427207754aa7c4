"""The term tables of a task: which reward, termination and event terms its yaml switches on, with their
parameters. Every term needs its yaml entry and every entry must name a term (see `blinddex.envs.task`), and an
entry's parameters must be exactly those its function takes: a misspelled or a missing parameter is one error
naming the parameters the term takes, when the config is validated (before a run directory is written) and again
when an env is built.
"""

from __future__ import annotations

import inspect
from typing import Any, Callable, Mapping

from blinddex.errors import ConfigError

KINDS = ("rewards", "terminations", "events")
# entry keys the environment reads itself (not passed to the term function), per kind
ENV_KEYS = {"rewards": ("weight", "fade_iterations"), "terminations": (), "events": ("interval_s", "ramp_iterations")}
# leading positional arguments the environment passes (the state; for events the env and the due rows)
POSITIONAL = {"rewards": 1, "terminations": 1, "events": 2}
# parameters the environment supplies itself when a term takes them (an event's curriculum strength)
SUPPLIED = {"rewards": (), "terminations": (), "events": ("scale",)}
REQUIRED_ENV_KEYS = {"rewards": ("weight",), "terminations": (), "events": ("interval_s",)}
# env keys listed after the term's own parameters in the descriptions (a reward's training-only fade)
ENV_OPTIONAL_LAST = ("fade_iterations",)
# parameters that take one of a few names, whichever term takes them (`mdp.DISTANCE_KERNELS` for the kernel)
CHOICES = {"kernel": ("gaussian", "linear")}


def term_params(kind: str, fn: Callable) -> tuple[list[str], list[str], bool]:
    """(required, optional, takes_any) parameter names of a term function beyond what the env passes itself."""
    params = list(inspect.signature(fn).parameters.values())[POSITIONAL[kind]:]
    required, optional, takes_any = [], [], False
    for p in params:
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            takes_any = True
        elif p.kind in (inspect.Parameter.VAR_POSITIONAL,) or p.name in SUPPLIED[kind]:
            continue
        elif p.default is inspect.Parameter.empty:
            required.append(p.name)
        else:
            optional.append(p.name)
    return required, optional, takes_any


def describe_params(kind: str, fn: Callable) -> str:
    """`a, b (optional: c)` plus the env's own keys: what an entry of this term may hold."""
    required, optional, _ = term_params(kind, fn)
    env_optional = [k for k in ENV_KEYS[kind] if k not in REQUIRED_ENV_KEYS[kind] and k not in ENV_OPTIONAL_LAST]
    names = ([*REQUIRED_ENV_KEYS[kind], *env_optional, *required] + [f"{o} (optional)" for o in optional]
             + [f"{k} (optional)" for k in ENV_KEYS[kind] if k in ENV_OPTIONAL_LAST])
    return ", ".join(names) or "no parameters"


def check_entry(kind: str, task: str, name: str, fn: Callable, entry: Mapping[str, Any]) -> None:
    """An entry of `task.<kind>.<name>` holds the parameters its term takes: none unknown, none missing."""
    required, optional, takes_any = term_params(kind, fn)
    known = {*ENV_KEYS[kind], *required, *optional}
    where = f"task.{kind}.{name}"
    unknown = [k for k in entry if k not in known]
    if unknown and not takes_any:
        raise ConfigError(f"{where} has no parameter {', '.join(map(repr, unknown))}: term {name!r} of task "
                          f"{task!r} takes {describe_params(kind, fn)}")
    missing = [k for k in (*REQUIRED_ENV_KEYS[kind], *required) if k not in entry]
    if missing:
        raise ConfigError(f"{where} misses {', '.join(map(repr, missing))}: term {name!r} of task {task!r} takes "
                          f"{describe_params(kind, fn)}")
    for k, choices in CHOICES.items():
        if k in entry and entry[k] not in choices:
            raise ConfigError(f"{where}.{k}={entry[k]!r} is not one of {', '.join(choices)}")
    if kind == "rewards" and entry.get("fade_iterations") is not None:
        from blinddex.envs.events import parse_ramp  # events imports this module
        parse_ramp(entry["fade_iterations"], f"{where}.fade_iterations")


def term_table(kind: str, terms: Mapping[str, Callable], cfg: Mapping[str, Any] | None, task: str,
               ) -> list[tuple[str, Callable, dict[str, Any]]]:
    """(name, term, entry) for every term with a non-null yaml entry; an entry without a term, a term without
    an entry, or an entry whose parameters the term does not take, is an error naming it."""
    cfg = dict(cfg or {})
    unknown = [k for k in cfg if k not in terms]
    if unknown:
        raise ConfigError(f"task.{kind} has no term called {', '.join(map(repr, unknown))} (task {task!r} defines: "
                          f"{', '.join(terms) or 'none'})")
    missing = [k for k in terms if k not in cfg]
    if missing:
        raise ConfigError(f"task {task!r}: every {kind[:-1]} term needs an entry in task.{kind} "
                          f"(null switches it off); missing: {', '.join(missing)}")
    table = []
    for k, fn in terms.items():
        if cfg[k] is None:
            continue
        if not isinstance(cfg[k], Mapping):
            raise ConfigError(f"task.{kind}.{k} must be a mapping of parameters or null, got {cfg[k]!r}: term {k!r} "
                              f"of task {task!r} takes {describe_params(kind, fn)}")
        check_entry(kind, task, k, fn, cfg[k])
        table.append((k, fn, dict(cfg[k])))
    return table


def check_task_terms(task_cls, task_cfg: Mapping[str, Any]) -> None:
    """Every reward, termination and event entry of a composed task config names a term of `task_cls` and holds
    exactly the parameters that term takes (the env builds the same tables)."""
    for kind in KINDS:
        terms = {"rewards": task_cls.reward_terms, "terminations": task_cls.termination_terms,
                 "events": task_cls.event_terms}[kind]
        term_table(kind, terms, task_cfg.get(kind), task_cls.name)


def term_key_error(task_cls, dotted_key: str) -> str | None:
    """For `task.<kind>.<term>.<param>`, a key the config does not have: the one-line error naming the
    parameters the term takes (None for any other key)."""
    parts = dotted_key.split(".")
    if len(parts) != 4 or parts[0] != "task" or parts[1] not in KINDS:
        return None
    kind, name, param = parts[1:]
    terms = {"rewards": task_cls.reward_terms, "terminations": task_cls.termination_terms,
             "events": task_cls.event_terms}[kind]
    if name not in terms:
        return (f"task.{kind} has no term called {name!r} (task {task_cls.name!r} defines: "
                f"{', '.join(terms) or 'none'})")
    _, optional, _ = term_params(kind, terms[name])
    env_optional = [k for k in ENV_KEYS[kind] if k not in REQUIRED_ENV_KEYS[kind]]
    if param in (*optional, *env_optional):  # a key the yaml leaves at its default: Hydra adds it with '+'
        return (f"task.{kind}.{name}.{param} is an optional parameter the task's yaml does not set: add it with "
                f"+{dotted_key}=<value> (term {name!r} of task {task_cls.name!r} takes "
                f"{describe_params(kind, terms[name])})")
    return (f"task.{kind}.{name} has no parameter {param!r}: term {name!r} of task {task_cls.name!r} takes "
            f"{describe_params(kind, terms[name])}")
