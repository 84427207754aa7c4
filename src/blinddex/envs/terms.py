"""The term tables of a task: which reward, termination and event terms its yaml switches on, with their
parameters. Every term needs its yaml entry and every entry must name a term (see `blinddex.envs.task`)."""

from __future__ import annotations

from typing import Any, Callable, Mapping

from blinddex.errors import ConfigError


def term_table(kind: str, terms: Mapping[str, Callable], cfg: Mapping[str, Any] | None, task: str,
               ) -> list[tuple[str, Callable, dict[str, Any]]]:
    """(name, term, entry) for every term with a non-null yaml entry; an entry without a term, or a term without
    an entry, is an error naming it."""
    cfg = dict(cfg or {})
    unknown = [k for k in cfg if k not in terms]
    if unknown:
        raise ConfigError(f"task.{kind} has no term called {', '.join(map(repr, unknown))} (task {task!r} defines: "
                          f"{', '.join(terms) or 'none'})")
    missing = [k for k in terms if k not in cfg]
    if missing:
        raise ConfigError(f"task {task!r}: every {kind[:-1]} term needs an entry in task.{kind} "
                          f"(null switches it off); missing: {', '.join(missing)}")
    return [(k, fn, dict(cfg[k])) for k, fn in terms.items() if cfg[k] is not None]
