"""Config location and the composed-config checks every entry point shares."""

from __future__ import annotations

from pathlib import Path

from blinddex.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def check_task_variant(task: str, variant: str) -> None:
    """Fail with the valid choices if `task` is unknown or does not support `variant`."""
    from blinddex.envs.task import get_task

    task_cls = get_task(task)
    if variant not in task_cls.variants:
        raise ConfigError(
            f"task {task!r} does not support variant {variant!r}; valid variants: {', '.join(task_cls.variants)}"
        )


def group_options(group: str) -> list[str]:
    """The option names of a config group (the yaml files in conf/<group>/)."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def precheck_group_overrides(argv: list[str], groups: tuple[str, ...] = ("task", "variant", "scale", "logger", "algo", "robot")) -> None:
    """Reject `group=name` overrides naming no config file, in one line, before Hydra composes anything.

    Sweep values (`a,b`) are checked one by one; `range(...)`, globs and interpolations are left to Hydra.
    """
    for arg in argv:
        key, sep, value = arg.partition("=")
        key = key.lstrip("+~")
        if not sep or key not in groups or any(c in value for c in "()*$[]{}"):
            continue
        valid = group_options(key)
        for name in value.split(","):
            if name and name not in valid:
                noun = {"task": "task", "variant": "variant"}.get(key, f"{key} option")
                raise ConfigError(f"unknown {noun} {name!r}; valid {noun}s: {', '.join(valid)}")
