"""Config location and the composed-config checks every entry point shares."""

from __future__ import annotations

import re
from pathlib import Path

from blinddex.errors import ConfigError

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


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


_RANGE = re.compile(r"^(\d+)-(\d+)$")
_RANGE_LIKE = re.compile(r"^\d+(-\d*)+$|^\d*(-\d+)+-$")


def expand_ranges(argv: list[str]) -> list[str]:
    """`key=A-B` (and `key=1,4-6,9`) become `key=A,...,B`: integer ranges, inclusive, for Hydra sweeps.

    Only comma-separated items that are exactly `<int>-<int>` are ranges; `range(...)`, other values and
    flags pass unchanged. A malformed range (`5-2`, `1-2-3`, `3-`) is an error naming it.
    """
    out = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep or arg.startswith("-") or any(c in value for c in "()[]{}$'\""):
            out.append(arg)
            continue
        items = []
        for item in value.split(","):
            m = _RANGE.match(item)
            if m:
                lo, hi = int(m.group(1)), int(m.group(2))
                if hi < lo:
                    raise ConfigError(f"malformed range {item!r} in {arg!r}: A-B needs A <= B")
                items.extend(str(i) for i in range(lo, hi + 1))
            elif _RANGE_LIKE.match(item):
                raise ConfigError(f"malformed range {item!r} in {arg!r}: expected A-B with integers A <= B")
            else:
                items.append(item)
        out.append(f"{key}={','.join(items)}")
    return out
