"""The task registry: every package (or module) of `blinddex.envs.tasks` that defines a `Task` subclass with a
`name` is a task.

Nothing central lists task names: a new task is a new package there (plus its yaml and tests).
"""

from __future__ import annotations

import importlib
import pkgutil
from functools import cache

from blinddex.envs import tasks as _tasks_pkg
from blinddex.envs.task import Task
from blinddex.errors import ConfigError


@cache
def all_tasks() -> dict[str, type[Task]]:
    """name -> Task class of every task package (imported once; the package exports its class)."""
    found: dict[str, type[Task]] = {}
    for info in sorted(pkgutil.iter_modules(_tasks_pkg.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{_tasks_pkg.__name__}.{info.name}")
        for obj in vars(module).values():
            # a class without a `name` is a base (as `ObjectTask`), not a task
            if (isinstance(obj, type) and issubclass(obj, Task) and "name" in vars(obj)
                    and (obj.__module__ == module.__name__ or obj.__module__.startswith(module.__name__ + "."))):
                if obj.name in found:
                    raise RuntimeError(f"two tasks are called {obj.name!r}: {found[obj.name]} and {obj}")
                found[obj.name] = obj
    return found


def task_names() -> list[str]:
    return sorted(all_tasks())


def get_task(name: str) -> type[Task]:
    """The task class called `name`; an unknown name lists the known ones."""
    tasks = all_tasks()
    if name not in tasks:
        raise ConfigError(f"unknown task {name!r}; valid tasks: {', '.join(sorted(tasks))}")
    return tasks[name]


def check_task_variant(task: str, variant: str) -> None:
    """Fail with the valid choices if `task` is unknown or does not support `variant`."""
    task_cls = get_task(task)
    if variant not in task_cls.variants:
        raise ConfigError(
            f"task {task!r} does not support variant {variant!r}; valid variants: {', '.join(task_cls.variants)}")
