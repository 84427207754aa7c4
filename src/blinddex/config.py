"""Typed configuration: the schemas behind the yaml files, the command-line checks every entry point shares.

Every yaml file in conf/ starts from a schema (a dataclass stored in Hydra's ConfigStore by `register_schemas`,
named in its defaults list as `/schema/<group>/<name>@_here_`):
the train config's top level, each task (`<task>_schema`, defined by the task module), the variant, the
robot, PPO, the logger and the evaluate config. A key that a schema does not declare, in a yaml file or on the
command line, is an error naming it; the values and their documentation stay in the yaml files.
`prepare_argv` composes the config of every job of a command before Hydra starts, so that such an error (or an
unknown group option, or a malformed range) is one line and exit status 2, and nothing has been written.
"""

from __future__ import annotations

import argparse
import os
import re
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from blinddex.envs.registry import all_tasks, get_task
from blinddex.errors import ConfigError
from blinddex.runs import note_existing_dirs
from blinddex.slurm import register_resolvers

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
register_resolvers()  # the Slurm launcher's sizing (${blinddex_gpus:...}, ...)


# ---------------------------------------------------------------------------- schemas (values live in conf/)
@dataclass
class WarpCfg:
    device: str = "cpu"
    nconmax: Optional[int] = 64
    njmax: Optional[int] = 320


@dataclass
class EnvCfg:
    num_envs: int = 4096
    nthread: int = 0
    backend: str = "batch"
    warp: WarpCfg = field(default_factory=WarpCfg)


@dataclass
class TrainLoopCfg:
    iterations: int = 1
    checkpoint_every: int = 100
    torch_threads: int = 0
    max_diverged_frac: float = 0.05
    precision: str = "auto"
    video_every: int = 500
    video_seconds: float = 4.0


@dataclass
class CurriculumCfg:
    push_ramp_iterations: Optional[List[int]] = None
    spawn_ramp_iterations: Optional[List[int]] = None


@dataclass
class EstimatorCfg:
    hidden: List[int] = field(default_factory=lambda: [256, 256, 256, 128])
    input_eps: float = 1e-2
    target_eps: float = 1e-4


@dataclass
class EvalCfg:
    enabled: bool = True
    episodes: int = 4096
    seed: int = 1000
    max_envs: int = 4096


@dataclass
class DaggerCfg:
    lr: float = 5e-4
    num_epochs: int = 5
    num_minibatches: int = 4
    max_grad_norm: float = 1.0
    beta_start: float = 1.0
    beta_decay_iterations: int = 50


@dataclass
class VariantCfg:
    name: str = "?"
    label: str = "?"  # the paper's name of the row (plots)
    policy_terms: List[str] = field(default_factory=list)
    history: int = 1
    se_feedback: bool = False
    learner: str = "ppo"
    teacher_variant: Optional[str] = None
    dagger: Optional[DaggerCfg] = None
    variable_stiffness: bool = False
    stiffness_logit_init: float = 2.0  # +VS: the actor's initial mean gain logit (alpha = sigmoid(2) = 0.88)


@dataclass
class RobotCfg:
    name: str = "?"
    mjcf: Optional[str] = None
    action_scale: float = 0.25
    decimation: int = 4
    self_collision: bool = True
    option: Dict[str, Any] = field(default_factory=dict)  # MuJoCo <option> attributes (checked by robot.py)
    floor_friction: float = 1.0
    max_qvel: float = 1000.0
    joints: List[Any] = field(default_factory=list)
    default_pose: Dict[str, Any] = field(default_factory=dict)
    feet: List[str] = field(default_factory=list)
    fall_bodies: List[str] = field(default_factory=list)


@dataclass
class PpoCfg:
    name: str = "ppo"
    steps_per_env: int = 24
    num_epochs: int = 5
    num_minibatches: int = 4
    gamma: float = 0.99
    lam: float = 0.95
    clip: float = 0.2
    entropy_coef: float = 0.001
    value_coef: float = 1.0
    max_grad_norm: float = 1.0
    lr: float = 3e-4
    schedule: str = "adaptive"
    desired_kl: float = 0.015
    adaptive_from: int = 1
    min_lr: float = 1.0e-5
    init_noise_std: float = 1.0
    actor_hidden: List[int] = field(default_factory=lambda: [1024, 512, 256])
    critic_hidden: List[int] = field(default_factory=lambda: [1024, 512, 256])
    normalizer_eps: float = 1e-2


@dataclass
class LoggerCfg:
    name: str = "none"
    mode: Optional[str] = None
    project: Optional[str] = None
    entity: Optional[str] = None


@dataclass
class TrainCfg:
    seed: int = 0
    runs_root: str = "runs"
    run_dir: str = "?"
    force: bool = False
    teacher: Optional[str] = None
    device: str = "auto"
    env: EnvCfg = field(default_factory=EnvCfg)
    train: TrainLoopCfg = field(default_factory=TrainLoopCfg)
    curriculum: CurriculumCfg = field(default_factory=CurriculumCfg)
    estimator: EstimatorCfg = field(default_factory=EstimatorCfg)
    eval: EvalCfg = field(default_factory=EvalCfg)
    task: Any = None  # each group brings its own schema
    variant: Any = None
    robot: Any = None
    algo: Any = None
    logger: Any = None


@dataclass
class EvaluateCfg:
    run: str = MISSING
    checkpoint: Optional[str] = None
    episodes: int = 4096
    seed: int = 1000
    max_envs: int = 4096
    nthread: int = 0
    out: Optional[str] = None


@cache
def register_schemas() -> None:
    """Store every schema in Hydra's ConfigStore (the yaml files name them in their defaults lists)."""
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainCfg)
    cs.store(name="evaluate_schema", node=EvaluateCfg)
    cs.store(group="schema/variant", name="variant", node=VariantCfg)
    cs.store(group="schema/robot", name="robot", node=RobotCfg)
    cs.store(group="schema/algo", name="ppo", node=PpoCfg)
    cs.store(group="schema/logger", name="logger", node=LoggerCfg)
    for name, task in all_tasks().items():
        cs.store(group="schema/task", name=name, node=task.Config)


register_schemas()


# ---------------------------------------------------------------------------- values a type cannot check
COUNTS = ("env.num_envs", "train.iterations", "train.checkpoint_every", "eval.episodes", "eval.max_envs",
          "algo.steps_per_env", "algo.num_epochs", "algo.num_minibatches", "algo.adaptive_from")
NON_NEGATIVE = ("seed", "env.nthread", "train.torch_threads", "eval.seed", "train.video_every")
FRACTIONS = ("train.max_diverged_frac",)
EVALUATE_COUNTS, EVALUATE_NON_NEGATIVE = ("episodes", "max_envs"), ("seed", "nthread")


def _get(cfg: dict[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        cfg = cfg[part]
    return cfg


def check_schema(cfg: dict[str, Any]) -> None:
    """Every key of a composed train config is declared by its schema (keys added with `+key=value` on the
    command line included, which Hydra lets through), and every value has the declared type."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    parts = {"task": get_task(cfg["task"]["name"]).Config, "variant": VariantCfg, "robot": RobotCfg,
             "algo": PpoCfg, "logger": LoggerCfg}
    checks = [("", TrainCfg, {k: v for k, v in cfg.items() if k not in parts})]
    checks += [(f"{key}.", schema, cfg[key]) for key, schema in parts.items()]
    for prefix, schema, values in checks:
        try:
            OmegaConf.merge(OmegaConf.structured(schema), values)
        except OmegaConfBaseException as exc:
            raise ConfigError(" ".join(config_error_line(exc, prefix).split())) from None


def check_ranges(cfg: dict[str, Any], counts=(), non_negative=(), fractions=()) -> None:
    """Counts >= 1, seeds and thread counts >= 0, fractions in [0, 1]: one error naming the key otherwise."""
    for key in counts:
        if _get(cfg, key) < 1:
            raise ConfigError(f"{key}={_get(cfg, key)} is not allowed: it counts, so it must be >= 1")
    for key in non_negative:
        if _get(cfg, key) < 0:
            raise ConfigError(f"{key}={_get(cfg, key)} is not allowed: it must be >= 0")
    for key in fractions:
        if not 0.0 <= _get(cfg, key) <= 1.0:
            raise ConfigError(f"{key}={_get(cfg, key)} is not allowed: it is a fraction, in [0, 1]")


def validated(cfg: dict[str, Any]) -> dict[str, Any]:
    """The composed train config, if every key is declared (`check_schema`), its values are in range
    (`check_ranges`) and the task supports the variant."""
    from blinddex.envs.registry import check_task_variant

    check_schema(cfg)
    check_ranges(cfg, COUNTS, NON_NEGATIVE, FRACTIONS)
    from blinddex.algos.precision import PRECISIONS
    from blinddex.envs.backends import BACKENDS

    if cfg["env"]["backend"] not in BACKENDS:
        raise ConfigError(f"env.backend={cfg['env']['backend']} is not allowed: one of {', '.join(BACKENDS)}")
    if cfg["train"]["precision"] not in PRECISIONS:
        raise ConfigError(f"train.precision={cfg['train']['precision']} is not allowed: one of {', '.join(PRECISIONS)}")
    from blinddex.algos.device import resolve_device

    # a GPU asked for where there is none is refused by the run itself, before it writes anything (on a cluster
    # the login node that submits has no GPU: only the name is checked here)
    resolve_device(cfg["device"], require_present=False)
    check_task_variant(cfg["task"]["name"], cfg["variant"]["name"])
    return cfg


def validated_evaluate(cfg: dict[str, Any]) -> dict[str, Any]:
    """The composed evaluate config, if its counts are >= 1 and its seed and thread count >= 0."""
    check_ranges(cfg, EVALUATE_COUNTS, EVALUATE_NON_NEGATIVE)
    return cfg


def check_writable_dir(path: str | Path, key: str) -> None:
    """`path` is a directory this process can write in, or one it can create (its nearest existing ancestor is
    a writable directory); one error naming the key otherwise."""
    p = Path(path).expanduser().absolute()
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        what = "is a file" if probe == p else f"cannot be created ({probe} is a file)"
        raise ConfigError(f"{key}={path} is not allowed: it {what}; it must be a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}={path} is not allowed: {probe} is not writable")


# ---------------------------------------------------------------------------- the command line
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


def parse_int_list(text: str, what: str = "value") -> list[int]:
    """`0-4`, `1,4-6,9` or `3` -> the integers, in order (ranges inclusive); anything else is an error naming it."""
    out: list[int] = []
    for item in str(text).split(","):
        item = item.strip()
        m = _RANGE.match(item)
        if m:
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise ConfigError(f"malformed range {item!r} in {what} {text!r}: A-B needs A <= B")
            out.extend(range(lo, hi + 1))
        elif item.isdigit():
            out.append(int(item))
        else:
            raise ConfigError(f"malformed {what} {text!r}: expected integers >= 0 and ranges A-B (e.g. 0-4 or 1,3,5-7)")
    return out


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


def _split_sweep(value: str) -> list[str]:
    """The alternatives of a basic-sweeper value `a,b,c` (commas inside brackets or quotes do not split)."""
    parts, depth, cur, quote = [], 0, "", None
    for ch in value:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[({":
            depth += 1
        elif ch in "])}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        cur += ch
    return parts + [cur]


def job_overrides(argv: list[str]) -> list[list[str]]:
    """Override lists that together use every value of every sweep (not the full grid): the first values of
    all sweeps, then each other value of each sweep in turn. Hydra's own keys and flags are left out."""
    multirun = any(a in ("-m", "--multirun") for a in argv)
    plain, sweeps = [], []
    for arg in argv:
        if arg.startswith("-") or arg.startswith(("hydra.", "hydra/", "+hydra", "~hydra")) or "=" not in arg:
            continue
        key, _, value = arg.partition("=")
        alternatives = _split_sweep(value) if multirun and not value.startswith(("range(", "choice(", "glob(")) else [value]
        if len(alternatives) > 1:
            sweeps.append((key, alternatives))
        else:
            plain.append(arg)
    base = plain + [f"{k}={alts[0]}" for k, alts in sweeps]
    jobs = [base]
    for i, (key, alts) in enumerate(sweeps):
        for alt in alts[1:]:
            jobs.append([a if not a.startswith(f"{key}=") else f"{key}={alt}" for a in base])
    return jobs


def config_error_line(exc: BaseException, key_prefix: str = "") -> str:
    """Hydra's / OmegaConf's composition error as one line naming the key (and the file, when it is in one)."""
    from omegaconf.errors import OmegaConfBaseException

    chain, e = [], exc
    while e is not None and e not in chain:
        chain.append(e)
        e = e.__cause__ or e.__context__
    where = ""
    for e in chain:
        m = re.search(r"Error merging '([^']+)'", str(e))
        if m:
            where = f"conf/{m.group(1)}.yaml: "
    for e in reversed(chain):
        if isinstance(e, OmegaConfBaseException) and getattr(e, "msg", None):
            key = getattr(e, "full_key", None)
            msg = str(e.msg).splitlines()[0]
            return f"{where}invalid config{f' key {key_prefix}{key}' if key else ''}: {msg}"
    return where + str(exc).strip().splitlines()[0]


def compose_config(config_name: str, overrides: list[str]) -> dict[str, Any]:
    """The config Hydra would compose for these overrides, resolved to plain containers (errors: one line)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config_name=config_name, overrides=overrides)
            return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]
    except ConfigError:
        raise
    except Exception as exc:  # Hydra and OmegaConf raise many types, each a problem with the user's input here
        raise ConfigError(config_error_line(exc)) from None


def prepare_argv(argv: list[str], config_name: str) -> list[str]:
    """The command line of a Hydra entry point, checked before Hydra runs: ranges expanded (`seed=0-4`), group
    options known, and the config of every job composed and validated (one line, exit 2, on any error)."""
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


from blinddex.cli import ArgumentParser, key_value_args, non_negative_int, positive  # noqa: F401
