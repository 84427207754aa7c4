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
    all sweeps, then each other value of each sweep in turn. Hydra's own keys and flags are left out. Hydra's
    override parser reads the values, so every sweep form is Hydra's: `a,b`, `choice(...)`, `range(...)`,
    `sort(...)`, `shuffle(...)`, `glob(...)` over a config group's options (conf/<group>/), quoted and bracketed
    commas that do not split. `interval(...)` is for sweepers that sample; Hydra's basic sweeper, the one
    blinddex launches with, refuses it, and so does this, in one line. Outside a multirun a sweep is composed
    as written (Hydra's error then says it needs --multirun)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import Glob, ValueType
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
        if not (multirun and override.is_sweep_override()):
            plain.append(arg)
            continue
        key = override.get_key_element()
        if not override.is_discrete_sweep():  # interval(...): Hydra's BasicSweeper raises the same
            raise ConfigError(f"{arg!r}: BasicSweeper does not support sweep type {override.value_type.name}: "
                              f"interval(a,b) is for sweepers that sample (Optuna, Nevergrad); list the values "
                              f"(a,b,c), or use range(start,stop[,step]) or choice(...)")
        if override.value_type == ValueType.GLOB_CHOICE_SWEEP:
            glob = override.value()
            assert isinstance(glob, Glob)
            group = override.key_or_group
            options = group_options(group) if (CONF_DIR / group).is_dir() else []
            values = glob.filter(options)
            if not values:
                where = f"the options of {group} ({', '.join(options)})" if options else \
                    f"{group}, which is not a config group (glob(...) sweeps over the files of conf/<group>/)"
                raise ConfigError(f"{arg!r} matches nothing: it sweeps over {where}")
        else:
            values = list(override.sweep_string_iterator())
        sweeps.append((key, values))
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
    """The command line of a Hydra entry point, checked before Hydra runs: flags first (Hydra's parser reads no
    flag after an override), values with non-ASCII characters quoted (`runs_root=runs/ünï`, which Hydra's
    lexer reads only quoted), ranges expanded (`seed=0-4`), group options known, every word an override, and
    the config of every job composed and validated (one line, exit 2, on any error)."""
    from blinddex.config.schema import check_devices_present, check_writable_dir, validated, validated_evaluate
    from blinddex.runs import note_existing_dirs

    if not CONF_DIR.is_dir():
        raise ConfigError(f"blinddex configs not found at {CONF_DIR}; install blinddex editable (pip install -e .)")
    check_options(argv)
    argv = flags_first(argv)
    argv = [quote_non_ascii(a) for a in argv]
    argv = expand_ranges(argv)
    precheck_group_overrides(argv)
    if any(a in INSPECT_FLAGS or a.startswith(("--cfg", "--info")) for a in argv):
        return argv  # Hydra's own inspection commands
    check_words(argv, config_name)
    multirun = any(a in ("-m", "--multirun") for a in argv)
    if config_name == "train" and multirun and _hydra_override(argv, "run_dir") is not None:
        # refused here, not in the job: by then Hydra has made the sweep directory and its multirun.yaml
        raise ConfigError("run_dir names one run; in a multirun choose the grid's root with runs_root=<dir> "
                          "(or hydra.sweep.dir=<dir>)")
    local = _hydra_override(argv, "hydra/launcher") in (None, "basic")  # jobs run here, not on a cluster's nodes
    for overrides in job_overrides(argv):
        cfg = compose_config(config_name, overrides)
        if config_name == "train":
            validated(cfg)
            if local:
                check_devices_present(cfg)
            target = (_hydra_override(argv, "hydra.sweep.dir" if multirun else "hydra.run.dir")
                      or (cfg["runs_root"] if multirun else cfg["run_dir"]))
            check_writable_dir(target, "runs_root" if multirun else "run_dir")
            # before Hydra makes the run directories: a start refused later removes those it made
            note_existing_dirs([Path(target)], depth=3 if multirun else 0)
        else:
            validated_evaluate(cfg)
    return argv


def flags_first(argv: list[str]) -> list[str]:
    """Hydra's flags (with the values of those that take one) before the overrides, in their order: Hydra's
    argument parser takes the overrides as one list and refuses a flag after it (`seed=0,1 -m`). A bare `--info`
    goes last instead: its value is optional, so before an override it would take the override as its value."""
    flags, rest, last, take = [], [], [], False
    for i, arg in enumerate(argv):
        if take:
            flags.append(arg)
            take = False
        elif arg in INFO_FLAGS and not takes_value(argv, i):
            last.append(arg)  # a bare --info before an override would take it as its value: it goes last
        elif arg.startswith("-") and arg != "-":
            flags.append(arg)
            take = takes_value(argv, i)
        else:
            rest.append(arg)
    return flags + rest + last


# a run of characters Hydra's lexer reads as one unquoted word (no separator, bracket, quote or space)
_WORD = re.compile(r"""[^\s,()\[\]{}='"$]+""")


def quote_non_ascii(arg: str) -> str:
    """`key=value` with every word of the value that holds a non-ASCII character quoted (`runs_root=runs/ünï`
    -> `runs_root='runs/ünï'`; in a sweep each item: `a/ü,b` -> `'a/ü',b`). Hydra's grammar takes any character
    in a quoted value but only ASCII ones unquoted; a quoted word is the same string. A value the user quoted
    already, a flag and an ASCII value pass unchanged."""
    key, sep, value = arg.partition("=")
    if not sep or arg.startswith("-") or value.isascii() or "'" in value or '"' in value:
        return arg

    def quoted(word: str) -> str:
        if word.isascii():
            return word
        stem = word.rstrip(BACKSLASH)  # a backslash before the closing quote would escape it: Hydra reads \\ as \
        return "'" + stem + BACKSLASH * 2 * (len(word) - len(stem)) + "'"

    return f"{key}={_WORD.sub(lambda m: quoted(m.group()), value)}"


BACKSLASH = "\\"


def check_words(argv: list[str], config_name: str) -> None:
    """Every word that is not a flag (or a flag's value) is an override, `key=value` or `~key`: a bare word
    (`evaluate runs/x`) is one line saying the key=value form, not Hydra's usage block."""
    take = False
    for i, arg in enumerate(argv):
        if take:
            take = False
            continue
        if arg.startswith("-"):
            take = takes_value(argv, i)
            continue
        if "=" in arg or arg.startswith("~"):
            continue
        if config_name == "evaluate":
            hint = f"run={arg}"
        else:
            groups = [g for g in ("task", "variant", "scale") if arg in group_options(g)]
            hint = f"{groups[0]}={arg}" if groups else (f"run_dir={arg}" if "/" in arg else f"<key>={arg}")
        raise ConfigError(f"{arg!r} is not an override: arguments are key=value (did you mean {hint}?); "
                          f"--help lists the keys")


# Hydra's command-line flags: those that inspect (print and exit), then those that take a value, then switches
INSPECT_FLAGS = ("-h", "--help", "--hydra-help", "-c", "--cfg", "-i", "--info", "--shell-completion", "-p",
                 "--package", "--version")
VALUE_FLAGS = ("-c", "--cfg", "-p", "--package", "-i", "--info", "-cp", "--config-path", "-cn", "--config-name",
               "-cd", "--config-dir", "--experimental-rerun")
# `--info` takes a value only when the next word is one of its choices (Hydra's `nargs="?"`)
INFO_FLAGS = ("-i", "--info")
INFO_CHOICES = ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath")


def takes_value(argv: list[str], i: int) -> bool:
    """Whether flag `argv[i]` takes the next word as its value (`--cfg job`, `--info defaults`; not `--info` followed
    by an override, nor `--flag=value`)."""
    flag, eq, _ = argv[i].partition("=")
    if flag not in VALUE_FLAGS or eq:
        return False
    if flag in INFO_FLAGS:
        return i + 1 < len(argv) and argv[i + 1] in INFO_CHOICES
    return True


SWITCHES = ("-m", "--multirun", "--resolve", "-sc", "--shell-completion", "-h", "--help", "--hydra-help",
            "--version")


def check_options(argv: list[str]) -> None:
    """Every `-flag` is one of Hydra's: an unknown one is one line (Hydra's own message is a usage block)."""
    skip = False
    for i, arg in enumerate(argv):
        if skip:
            skip = False
            continue
        if not arg.startswith("-") or arg == "-":
            continue
        flag = arg.split("=", 1)[0]
        if flag in VALUE_FLAGS:
            skip = takes_value(argv, i)
        elif flag not in SWITCHES:
            raise ConfigError(f"unknown option {arg!r}: overrides are key=value, and --help lists the options")


def _hydra_override(argv: list[str], key: str) -> str | None:
    for arg in argv:
        k, sep, v = arg.partition("=")
        if sep and k.lstrip("+") == key:
            return v
    return None
