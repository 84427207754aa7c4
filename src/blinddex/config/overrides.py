"""The command line of the Hydra entry points (train, evaluate), checked before Hydra starts.

`prepare_argv` expands integer ranges (`seed=0-4`), refuses unknown flags and group options, then composes and
validates the config of every job (`blinddex.config.schema`), so that any error is one line and exit status 2,
and nothing has been written. Hydra parses the overrides themselves (`job_overrides` uses its override parser).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from blinddex.cli import parse_int_list
from blinddex.config import CONF_DIR
from blinddex.errors import ConfigError


def group_options(group: str) -> list[str]:
    """The option names of a config group (the yaml files in conf/<group>/)."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


GROUPS = ("task", "variant", "scale", "logger", "algo", "robot")


def precheck_group_overrides(argv: list[str], groups: tuple[str, ...] = GROUPS) -> None:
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
            if _RANGE.match(item):
                items.extend(str(i) for i in parse_int_list(item, f"{key} range"))
            elif _RANGE_LIKE.match(item):
                raise ConfigError(f"malformed range {item!r} in {arg!r}: expected A-B with integers A <= B")
            else:
                items.append(item)
        out.append(f"{key}={','.join(items)}")
    return out


def job_overrides(argv: list[str]) -> list[list[str]]:
    """Override lists that together use every value of every sweep (not the full grid): the first values of
    all sweeps, then each other value of each sweep in turn. Hydra's own keys and flags are left out; Hydra's
    override parser reads the values (`a,b`, `choice(...)`, `range(...)`; quoted and bracketed commas do not
    split); a glob sweep, which only Hydra's config loader can enumerate, is composed as it is written."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import ValueType
    from hydra.errors import HydraException

    multirun = any(a in ("-m", "--multirun") for a in argv)
    args = [a for a in argv if not a.startswith("-") and ("=" in a or a.startswith("~"))  # `~key` deletes a key
            and not a.startswith(("hydra.", "hydra/", "+hydra", "~hydra"))]
    parser = OverridesParser.create()
    plain, sweeps = [], []
    for arg in args:
        try:
            (override,) = parser.parse_overrides([arg])
        except HydraException as exc:
            raise ConfigError(f"malformed override {arg!r}: {str(exc).strip().splitlines()[0]}") from None
        if multirun and override.is_sweep_override() and override.value_type != ValueType.GLOB_CHOICE_SWEEP:
            sweeps.append((override.get_key_element(), list(override.sweep_string_iterator())))
        else:
            plain.append(arg)
    base = plain + [f"{key}={values[0]}" for key, values in sweeps]
    jobs = [base]
    for i, (key, values) in enumerate(sweeps):
        for value in values[1:]:
            job = list(base)
            job[len(plain) + i] = f"{key}={value}"
            jobs.append(job)
    return jobs


def compose_config(config_name: str, overrides: list[str], _explain: bool = True) -> dict[str, Any]:
    """The config Hydra would compose for these overrides, resolved to plain containers (errors: one line)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from blinddex.config.schema import config_error_line  # importing it stores the schemas Hydra composes with

    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name=config_name, overrides=overrides)
            return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    except ConfigError:
        raise
    except Exception as exc:  # Hydra and OmegaConf raise many types, each a problem with the user's input here
        hint = _term_parameter_error(exc, config_name, overrides) if _explain else None
        raise ConfigError(hint or config_error_line(exc)) from None


def _term_parameter_error(exc: BaseException, config_name: str, overrides: list[str]) -> str | None:
    """A key refused under `task.<rewards|terminations|events>.<term>` (a misspelled parameter): the error that
    names the parameters the term takes, read from the task the other overrides choose."""
    from omegaconf.errors import OmegaConfBaseException

    from blinddex.envs.registry import get_task
    from blinddex.envs.terms import term_key_error

    e, key, seen = exc, None, []
    while e is not None and e not in seen and key is None:
        seen.append(e)
        if isinstance(e, OmegaConfBaseException) and getattr(e, "full_key", None):
            key = str(e.full_key)
        e = e.__cause__ or e.__context__
    if key is None or not key.startswith("task."):
        return None
    asked = [o for o in overrides if o.split("=", 1)[0].lstrip("+~").startswith(key)]
    if len(asked) != 1:
        return None
    key = asked[0].split("=", 1)[0].lstrip("+~")  # the parameter, also where the error names its term
    try:
        task = compose_config(config_name, [o for o in overrides if o not in asked], _explain=False)["task"]["name"]
    except ConfigError:
        return None
    return term_key_error(get_task(task), key)


def prepare_argv(argv: list[str], config_name: str) -> list[str]:
    """The command line of a Hydra entry point, checked before Hydra runs: ranges expanded (`seed=0-4`), group
    options known, and the config of every job composed and validated (one line, exit 2, on any error)."""
    from blinddex.config.schema import check_writable_dir, validated, validated_evaluate
    from blinddex.runs import note_existing_dirs

    if not CONF_DIR.is_dir():
        raise ConfigError(f"blinddex configs not found at {CONF_DIR}; install blinddex editable (pip install -e .)")
    argv = expand_ranges(argv)
    check_options(argv)
    precheck_group_overrides(argv)
    if any(a in INSPECT_FLAGS or a.startswith(("--cfg", "--info")) for a in argv):
        return argv  # Hydra's own inspection commands
    for overrides in job_overrides(argv):
        cfg = compose_config(config_name, overrides)
        if config_name == "train":
            validated(cfg)
            multirun = any(a in ("-m", "--multirun") for a in argv)
            target = (_hydra_override(argv, "hydra.sweep.dir" if multirun else "hydra.run.dir")
                      or (cfg["runs_root"] if multirun else cfg["run_dir"]))
            check_writable_dir(target, "runs_root" if multirun else "run_dir")
            # before Hydra makes the run directories: a start refused later removes those it made
            note_existing_dirs([Path(target)], depth=3 if multirun else 0)
        else:
            validated_evaluate(cfg)
    return argv


# Hydra's command-line flags: those that inspect (print and exit), then those that take a value, then switches
INSPECT_FLAGS = ("-h", "--help", "--hydra-help", "-c", "--cfg", "-i", "--info", "--shell-completion", "-p",
                 "--package", "--version")
VALUE_FLAGS = ("-c", "--cfg", "-p", "--package", "-i", "--info", "-cp", "--config-path", "-cn", "--config-name",
               "-cd", "--config-dir", "--experimental-rerun")
SWITCHES = ("-m", "--multirun", "--resolve", "-sc", "--shell-completion", "-h", "--help", "--hydra-help",
            "--version")


def check_options(argv: list[str]) -> None:
    """Every `-flag` is one of Hydra's: an unknown one is one line (Hydra's own message is a usage block)."""
    skip = False
    for arg in argv:
        if skip:
            skip = False
            continue
        if not arg.startswith("-") or arg == "-":
            continue
        flag = arg.split("=", 1)[0]
        if flag in VALUE_FLAGS:
            skip = "=" not in arg
        elif flag not in SWITCHES:
            raise ConfigError(f"unknown option {arg!r}: overrides are key=value, and --help lists the options")


def _hydra_override(argv: list[str], key: str) -> str | None:
    for arg in argv:
        k, sep, v = arg.partition("=")
        if sep and k.lstrip("+") == key:
            return v
    return None
