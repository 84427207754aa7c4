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
